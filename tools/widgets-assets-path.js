// Tell the widget manager (embed-amd.js) that its font files sit next to it in the
// book's vendor/ folder; without this it looks for them relative to each page.
window.__jupyter_widgets_assets_path__ = new URL(".", document.currentScript.src).href;
