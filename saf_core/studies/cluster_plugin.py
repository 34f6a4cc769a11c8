"""The dask worker plugin that warms saf_core's compiled kernels (imports ``distributed``,
so it is kept apart from ``saf_core.studies.cluster``, which ``import saf_core`` loads)."""
from distributed import WorkerPlugin

from .cluster import package_fingerprint, warm_if_same_code


class WarmKernels(WorkerPlugin):
    """:func:`saf_core.studies.cluster.warm_kernels` when a worker starts, joins later or is
    restarted by its nanny: once per worker process, not per task; skipped on a worker
    whose saf_core differs from the client's that registered the plugin."""

    name = "saf_core-warm-kernels"

    def __init__(self):
        self.fingerprint = package_fingerprint()

    def setup(self, worker):
        warm_if_same_code(self.fingerprint)
