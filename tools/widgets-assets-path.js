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
