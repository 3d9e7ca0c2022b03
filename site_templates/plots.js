// Draws each figure when it comes near the viewport (IntersectionObserver): a page of many plots
// opens at the cost of its first screen. The figures' specs are JSON beside their divs
// (coopws.report.site.plot_html); plotly.js decodes their base64 typed arrays. Offline: no network.
// A figure with a static preview (a 3D scene: seconds of software WebGL) is drawn when it is clicked.
(function () {
  "use strict";
  var MARGIN = 300;  // px beyond the viewport: a plot is drawn just before it is scrolled to
  // a page of 2D figures loads plotly.js's 2D bundle; its 3D figures (drawn on a click) load the
  // full bundle once, kept apart so that window.Plotly stays the one that drew the 2D figures
  var tag = document.querySelector("script[data-plotly]");
  var full = tag && tag.getAttribute("data-plotly") === "plotly.min.js" ? window.Plotly : null;
  var waiting = [];
  function withFull(then) {
    if (full) { then(full); return; }
    waiting.push(then);
    if (waiting.length > 1) { return; }
    var base = window.Plotly, script = document.createElement("script");
    script.src = "assets/plotly.min.js";
    script.onload = function () {
      full = window.Plotly;
      window.Plotly = base;
      waiting.forEach(function (f) { f(full); });
      waiting = [];
    };
    document.head.appendChild(script);
  }
  function draw(gd) {
    if (!gd || gd.hasAttribute("data-drawn") || !window.Plotly) { return; }
    var el = document.querySelector('script.plot-spec[data-fig="' + gd.id + '"]');
    if (!el) { return; }
    gd.setAttribute("data-drawn", "");
    var spec = JSON.parse(el.textContent);
    var plot = function (P) {
      gd.textContent = "";  // the preview, if any
      P.newPlot(gd, spec.data, spec.layout, spec.config).then(function () {
        gd.dispatchEvent(new CustomEvent("coopws:drawn"));
      });
    };
    if (gd.hasAttribute("data-preview")) { withFull(plot); } else { plot(window.Plotly); }
  }
  window.coopwsDraw = draw;  // lambda.js draws a figure whose slider is moved
  var divs = Array.prototype.slice.call(
    document.querySelectorAll(".plotly-graph-div[data-plot]:not([data-preview])"));
  document.querySelectorAll(".plotly-graph-div[data-preview] .plot-preview").forEach(function (b) {
    b.addEventListener("click", function () { draw(b.parentNode); });
  });
  // the first screen now, synchronously (this script runs at the end of the body, after the CSS)
  var height = window.innerHeight || document.documentElement.clientHeight;
  var later = divs.filter(function (gd) {
    var r = gd.getBoundingClientRect();
    if (r.bottom >= -MARGIN && r.top <= height + MARGIN) { draw(gd); return false; }
    return true;
  });
  if (!("IntersectionObserver" in window)) { later.forEach(draw); return; }
  var seen = new IntersectionObserver(function (entries) {
    entries.forEach(function (e) {
      if (e.isIntersecting) { seen.unobserve(e.target); draw(e.target); }
    });
  }, { rootMargin: MARGIN + "px 0px" });
  later.forEach(function (gd) { seen.observe(gd); });
})();
