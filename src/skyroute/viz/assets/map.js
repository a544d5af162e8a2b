// skyroute offline map: pan/zoom, layer toggles, route metrics, lon/lat readout.
// Plain JavaScript, no libraries, no network unless the user turns the optional
// OpenStreetMap background on. The data are in <script id="skyroute-data">.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("skyroute-data").textContent);
  var svg = document.getElementById("map");
  var home = data.view.slice(); // [x, y, w, h] in SVG units (x east [m], y = -north [m])
  var view = home.slice();
  var tip = document.getElementById("tooltip");
  var info = document.getElementById("info");
  var coords = document.getElementById("coords");
  var tilesGroup = document.getElementById("layer-tiles");
  var pinned = null;

  function applyView() {
    svg.setAttribute("viewBox", view.join(" "));
    if (tilesOn()) scheduleTiles();
  }

  // -- coordinates ------------------------------------------------------------------
  function svgPoint(evt) {
    var pt = svg.createSVGPoint();
    pt.x = evt.clientX;
    pt.y = evt.clientY;
    var m = svg.getScreenCTM();
    if (!m) return null;
    return pt.matrixTransform(m.inverse());
  }

  // local (x, y) [m] -> [lon, lat] by bilinear interpolation in the embedded grid
  function toLonLat(x, y) {
    var g = data.grid;
    if (!g) return null;
    var fx = (x - g.x0) / g.dx, fy = (y - g.y0) / g.dy;
    var i = Math.min(Math.max(Math.floor(fx), 0), g.nx - 2);
    var j = Math.min(Math.max(Math.floor(fy), 0), g.ny - 2);
    var tx = fx - i, ty = fy - j;
    function at(arr) {
      var a = arr[j * g.nx + i], b = arr[j * g.nx + i + 1];
      var c = arr[(j + 1) * g.nx + i], d = arr[(j + 1) * g.nx + i + 1];
      return (a * (1 - tx) + b * tx) * (1 - ty) + (c * (1 - tx) + d * tx) * ty;
    }
    return [at(g.lon), at(g.lat)];
  }

  // [lon, lat] -> local (x, y) [m] with the embedded affine fit (background tiles only)
  function toLocal(lon, lat) {
    var a = data.affine;
    var u = lon - a.lon0, v = lat - a.lat0;
    return [a.m[0] * u + a.m[1] * v + a.m[2], a.m[3] * u + a.m[4] * v + a.m[5]];
  }

  function showCoords(evt) {
    var p = svgPoint(evt);
    if (!p) return;
    var x = p.x, y = -p.y;
    var ll = toLonLat(x, y);
    if (ll) {
      coords.textContent = "lat " + ll[1].toFixed(6) + ", lon " + ll[0].toFixed(6) +
        "  (x " + x.toFixed(1) + " m, y " + y.toFixed(1) + " m)";
    } else {
      coords.textContent = "x " + x.toFixed(1) + " m, y " + y.toFixed(1) + " m";
    }
  }

  // -- pan and zoom -----------------------------------------------------------------
  var drag = null;
  svg.addEventListener("wheel", function (evt) {
    evt.preventDefault();
    var p = svgPoint(evt);
    if (!p) return;
    var k = Math.pow(1.0015, evt.deltaY);
    var w = view[2] * k, h = view[3] * k;
    var minW = data.minWidth, maxW = home[2] * 8;
    if (w < minW) { k = minW / view[2]; w = minW; h = view[3] * k; }
    if (w > maxW) { k = maxW / view[2]; w = maxW; h = view[3] * k; }
    view = [p.x - (p.x - view[0]) * k, p.y - (p.y - view[1]) * k, w, h];
    applyView();
  }, { passive: false });
  svg.addEventListener("pointerdown", function (evt) {
    if (evt.button !== 0) return;
    drag = { x: evt.clientX, y: evt.clientY, view: view.slice(), moved: false };
    svg.setPointerCapture(evt.pointerId);
  });
  svg.addEventListener("pointermove", function (evt) {
    showCoords(evt);
    if (!drag) return;
    var m = svg.getScreenCTM();
    if (!m) return;
    var dx = (evt.clientX - drag.x) / m.a, dy = (evt.clientY - drag.y) / m.d;
    if (Math.abs(evt.clientX - drag.x) + Math.abs(evt.clientY - drag.y) > 3) drag.moved = true;
    view = [drag.view[0] - dx, drag.view[1] - dy, drag.view[2], drag.view[3]];
    applyView();
  });
  function endDrag(evt) {
    if (drag && svg.hasPointerCapture(evt.pointerId)) svg.releasePointerCapture(evt.pointerId);
    window.setTimeout(function () { drag = null; }, 0);
  }
  svg.addEventListener("pointerup", endDrag);
  svg.addEventListener("pointercancel", endDrag);
  function zoomBy(k) {
    var cx = view[0] + view[2] / 2, cy = view[1] + view[3] / 2;
    view = [cx - view[2] * k / 2, cy - view[3] * k / 2, view[2] * k, view[3] * k];
    applyView();
  }
  document.getElementById("zoom-in").addEventListener("click", function () { zoomBy(1 / 1.5); });
  document.getElementById("zoom-out").addEventListener("click", function () { zoomBy(1.5); });
  document.getElementById("zoom-reset").addEventListener("click", function () {
    view = home.slice();
    applyView();
  });

  // -- layers -------------------------------------------------------------------------
  function bindToggle(name) {
    var box = document.getElementById("toggle-" + name);
    var layer = document.getElementById("layer-" + name);
    if (!box || !layer) return;
    function sync() { layer.style.display = box.checked ? "" : "none"; }
    box.addEventListener("change", sync);
    sync();
  }
  ["cells", "buildings", "routes"].forEach(bindToggle);

  // -- tooltips: routes and buildings ---------------------------------------------------
  function fmt(v) {
    if (typeof v === "number") return Math.abs(v) >= 100 ? v.toFixed(1) : String(+v.toPrecision(4));
    return String(v);
  }
  function table(title, rows) {
    var h = "<b>" + escapeHtml(title) + "</b><table>";
    rows.forEach(function (r) {
      h += "<tr><td>" + escapeHtml(r[0]) + "</td><td>" + escapeHtml(fmt(r[1])) + "</td></tr>";
    });
    return h + "</table>";
  }
  function escapeHtml(s) {
    return String(s).replace(/[&<>"]/g, function (c) {
      return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c];
    });
  }
  function routeHtml(i) {
    var r = data.routes[i];
    var rows = [];
    Object.keys(r.metrics).forEach(function (k) { rows.push([k, r.metrics[k]]); });
    return table(r.name, rows);
  }
  function buildingHtml(i) {
    var b = data.buildings[i];
    var rows = [["height [m]", b[1] === null ? "unknown" : b[1]], ["blocks the flight level", b[3] ? "yes" : "no"]];
    if (b[2]) rows.push(["id", b[2]]);
    return table(b[0] || "building", rows);
  }
  function showTip(evt, html) {
    tip.innerHTML = html;
    tip.style.display = "block";
    var pad = 14, w = tip.offsetWidth, h = tip.offsetHeight;
    var x = evt.clientX + pad, y = evt.clientY + pad;
    if (x + w > window.innerWidth) x = evt.clientX - w - pad;
    if (y + h > window.innerHeight) y = evt.clientY - h - pad;
    tip.style.left = x + "px";
    tip.style.top = y + "px";
  }
  function hideTip() { tip.style.display = "none"; }
  function selectRoute(i) {
    pinned = i;
    var all = svg.querySelectorAll(".route");
    for (var k = 0; k < all.length; k++) all[k].classList.toggle("selected", +all[k].dataset.i === i);
    info.innerHTML = i === null ? "Click a route for its metrics." : routeHtml(i);
  }
  svg.addEventListener("mousemove", function (evt) {
    var t = evt.target;
    if (t.dataset && t.dataset.i !== undefined && t.classList.contains("hit")) {
      showTip(evt, routeHtml(+t.dataset.i));
    } else if (t.dataset && t.dataset.b !== undefined) {
      showTip(evt, buildingHtml(+t.dataset.b));
    } else {
      hideTip();
    }
  });
  svg.addEventListener("mouseleave", function () { hideTip(); coords.textContent = ""; });
  svg.addEventListener("click", function (evt) {
    if (drag && drag.moved) return;
    var t = evt.target;
    if (t.dataset && t.dataset.i !== undefined && t.classList.contains("hit")) selectRoute(+t.dataset.i);
  });
  var items = document.querySelectorAll(".route-item");
  for (var n = 0; n < items.length; n++) {
    items[n].addEventListener("click", function () { selectRoute(+this.dataset.i); });
  }

  // -- optional OpenStreetMap background (off by default; needs the network) --------------
  var tilesBox = document.getElementById("toggle-tiles");
  var tileTimer = null;
  function tilesOn() { return !!(tilesBox && tilesBox.checked && data.grid); }
  function scheduleTiles() {
    if (tileTimer) window.clearTimeout(tileTimer);
    tileTimer = window.setTimeout(drawTiles, 150);
  }
  function drawTiles() {
    while (tilesGroup.firstChild) tilesGroup.removeChild(tilesGroup.firstChild);
    if (!tilesOn()) return;
    var px = svg.clientWidth || 800;
    var mpp = view[2] / px;
    var c = toLonLat(view[0] + view[2] / 2, -(view[1] + view[3] / 2));
    var z = Math.round(Math.log2(156543.03 * Math.cos(c[1] * Math.PI / 180) / mpp));
    z = Math.max(0, Math.min(19, z));
    var nw = toLonLat(view[0], -view[1]), se = toLonLat(view[0] + view[2], -(view[1] + view[3]));
    function tx(lon) { return (lon + 180) / 360 * Math.pow(2, z); }
    function ty(lat) {
      var r = lat * Math.PI / 180;
      return (1 - Math.log(Math.tan(r) + 1 / Math.cos(r)) / Math.PI) / 2 * Math.pow(2, z);
    }
    function lon(x) { return x / Math.pow(2, z) * 360 - 180; }
    function lat(y) {
      var n = Math.PI - 2 * Math.PI * y / Math.pow(2, z);
      return 180 / Math.PI * Math.atan(0.5 * (Math.exp(n) - Math.exp(-n)));
    }
    var x0 = Math.floor(tx(nw[0])), x1 = Math.floor(tx(se[0]));
    var y0 = Math.floor(ty(nw[1])), y1 = Math.floor(ty(se[1]));
    if ((x1 - x0 + 1) * (y1 - y0 + 1) > 80) return;
    var ns = "http://www.w3.org/2000/svg";
    for (var i = x0; i <= x1; i++) {
      for (var j = y0; j <= y1; j++) {
        var a = toLocal(lon(i), lat(j)), b = toLocal(lon(i + 1), lat(j + 1));
        var img = document.createElementNS(ns, "image");
        img.setAttribute("href", "https://tile.openstreetmap.org/" + z + "/" + i + "/" + j + ".png");
        img.setAttribute("x", a[0]);
        img.setAttribute("y", -a[1]);
        img.setAttribute("width", b[0] - a[0]);
        img.setAttribute("height", a[1] - b[1]);
        img.setAttribute("preserveAspectRatio", "none");
        tilesGroup.appendChild(img);
      }
    }
  }
  if (tilesBox) {
    tilesBox.addEventListener("change", function () {
      tilesGroup.style.display = tilesBox.checked ? "" : "none";
      document.getElementById("osm-attribution").style.display = tilesBox.checked ? "" : "none";
      drawTiles();
    });
  }

  selectRoute(null);
  applyView();
  document.body.setAttribute("data-ready", "1");
})();
