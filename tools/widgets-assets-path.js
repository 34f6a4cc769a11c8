// Runs before require.js and the widget manager (embed-amd.js), from the book's vendor/
// folder.  The manager's bundles work out where their font files live from their own
// module URLs (requirejs module ids under "@jupyter-widgets/"), which by default resolve
// relative to each page.  Point those ids, and the manager's asset path, at this folder,
// where the build script copies the fonts; nothing is fetched from anywhere else.
(function () {
  var here = new URL(".", document.currentScript.src).href;
  var folder = here.replace(/\/$/, "");
  window.__jupyter_widgets_assets_path__ = here;
  // A global `require` object defined before require.js loads is its configuration.
  window.require = {
    paths: {
      "@jupyter-widgets/html-manager/dist": folder,
      "@jupyter-widgets": folder
    }
  };
})();

// The widget manager typesets widget labels with MathJax 2's `MathJax.Hub.Queue`, but the
// book loads MathJax 3, which has no `Hub`: every widget page threw "Cannot read
// properties of undefined (reading 'Queue')".  Whichever object is `window.MathJax` (the
// configuration first, MathJax 3 once loaded) gets a non-enumerable `Hub.Queue` that
// hands the element to MathJax 3's typesetPromise after its start-up.
(function () {
  function typesetLater(element) {
    var mj = window.MathJax;
    if (!element || !mj || typeof mj.typesetPromise !== "function") return;
    var ready = (mj.startup && mj.startup.promise) || Promise.resolve();
    ready.then(function () { return mj.typesetPromise([element]); }).catch(function () {});
  }
  function addHub(mj) {
    if (!mj || typeof mj !== "object" || mj.Hub) return;
    Object.defineProperty(mj, "Hub", {
      configurable: true, enumerable: false,
      value: {
        Queue: function () {
          for (var i = 0; i < arguments.length; i++) {
            var job = arguments[i];
            if (Array.isArray(job) && job[0] === "Typeset") typesetLater(job[2]);
          }
        }
      }
    });
  }
  var current = window.MathJax;
  addHub(current);
  Object.defineProperty(window, "MathJax", {
    configurable: true, enumerable: true,
    get: function () { return current; },
    set: function (value) { current = value; addHub(value); }
  });
})();
