/* skyroute web planner: MapLibre GL JS map of a basemap, buildings, risk cells, zones and routes.
 *
 * Plain JavaScript, no build step. Reads its configuration from the JSON block
 * #skyroute-data. Mode "service": layers come from the /v1 API, the user places A,
 * B and via points and the page plans; mode "file" (skyroute view): everything is
 * inlined and the routes are the ones written into the file. Every map property
 * reaches the page through textContent, never as markup. No request ever leaves
 * the page's origin.
 *
 * One plan state (state.plan: the points A, vias, B, the options and the route
 * planned for exactly those) is what the map, the panel and the downloads show;
 * a download is that route written in the format asked for, never a new plan.
 * Test hooks (docs/web.md): body[data-ready], body[data-route-status],
 * body[data-route-warning], body[data-zones], window.skyroute.state.
 */
(function () {
  "use strict";

  var cfg = JSON.parse(document.getElementById("skyroute-data").textContent);
  var SERVICE = cfg.mode === "service";
  var HAS_CELLS = SERVICE || Boolean(cfg.layers && cfg.layers[cfg.maps[0].id].cells);
  var ROUTE_COLORS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"];
  var EMPTY = { type: "FeatureCollection", features: [] };
  var ZONES_POLL_MS = 3000;
  var LIMITS = { snap: [0, 200], "risk-weight": [0, 100] };
  var info = cfg.maps[0];

  var state = {
    info: info, mode: "A", routes: [], selected: -1, planning: 0, airspace: null, zones: EMPTY,
    plan: { A: null, B: null, vias: [], options: {}, route: null },
    markers: { A: null, B: null, vias: [] }, draw: null, warning: false
  };

  // -- DOM helpers (text only) --------------------------------------------------------------
  function $(id) { return document.getElementById(id); }
  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    if (attrs) { Object.keys(attrs).forEach(function (k) { e.setAttribute(k, attrs[k]); }); }
    if (text !== undefined && text !== null) { e.textContent = String(text); }
    return e;
  }
  function clear(node) { while (node.firstChild) { node.removeChild(node.firstChild); } }
  function fmt(v, digits, unit) {
    if (v === null || v === undefined || typeof v !== "number" || !isFinite(v)) { return "–"; }
    var text = v !== 0 && Math.abs(v) < Math.pow(10, -digits) ? String(Number(v.toPrecision(2))) : v.toFixed(digits);
    return text + (unit ? " " + unit : "");
  }
  function setStatus(text, kind) {
    var s = $("status");
    s.textContent = text || "";
    s.className = kind || "";
  }
  function phone() { return window.matchMedia("(max-width: 640px)").matches; }
  function touch() { return window.matchMedia("(pointer: coarse)").matches || "ontouchstart" in window; }
  var TAP = touch() ? "Tap" : "Click";
  function prettyName(s) {
    var t = String(s || "").replace(/[_-]+/g, " ").trim();
    return t ? t.charAt(0).toUpperCase() + t.slice(1) : "skyroute planner";
  }

  // -- API ------------------------------------------------------------------------------------
  function headers(extra) {
    var h = { "Content-Type": "application/json" };
    var key = $("api-key").value;
    if (key) { h["X-API-Key"] = key; }
    return Object.assign(h, extra || {});
  }
  function apiUrl(path) { return cfg.api + "/maps/" + encodeURIComponent(info.id) + path; }
  function problemText(resp, body) {
    if (body && typeof body === "object" && body.detail) { return body.detail; }
    return "the service answered " + resp.status;
  }
  function call(method, path, body) {
    var init = { method: method, headers: headers() };
    if (body !== undefined) { init.body = JSON.stringify(body); }
    return fetch(apiUrl(path), init).then(function (resp) {
      var ct = resp.headers.get("Content-Type") || "";
      var read = ct.indexOf("json") >= 0 ? resp.json() : resp.text();
      return read.then(function (b) {
        if (!resp.ok) { var e = new Error(problemText(resp, b)); e.status = resp.status; e.body = b; throw e; }
        return b;
      });
    });
  }

  // -- geometry ---------------------------------------------------------------------------------
  function cellsFromCompact(c) {
    // leaves as integer corners (finest units) -> GeoJSON polygons in lon/lat (bilinear in the grid)
    var u = c.unit_m, ox = c.origin[0], oy = c.origin[1], g = c.grid, n = g.n, b = g.box;
    var sx = (n - 1) / (b[2] - b[0]), sy = (n - 1) / (b[3] - b[1]);
    function ll(x, y) {
      var fx = Math.min(Math.max((x - b[0]) * sx, 0), n - 1), fy = Math.min(Math.max((y - b[1]) * sy, 0), n - 1);
      var i = Math.min(Math.floor(fx), n - 2), j = Math.min(Math.floor(fy), n - 2), tx = fx - i, ty = fy - j;
      var k = j * n + i;
      function lerp(a) {
        return (a[k] * (1 - tx) + a[k + 1] * tx) * (1 - ty) + (a[k + n] * (1 - tx) + a[k + n + 1] * tx) * ty;
      }
      return [lerp(g.lon), lerp(g.lat)];
    }
    var feats = new Array(c.x.length);
    for (var q = 0; q < c.x.length; q++) {
      var x0 = ox + c.x[q] * u, y0 = oy + c.y[q] * u, s = c.s[q] * u;
      var p0 = ll(x0, y0), p1 = ll(x0 + s, y0), p2 = ll(x0 + s, y0 + s), p3 = ll(x0, y0 + s);
      feats[q] = { type: "Feature", properties: { zone: c.zone[q], size_m: s },
                   geometry: { type: "Polygon", coordinates: [[p0, p1, p2, p3, p0]] } };
    }
    return { type: "FeatureCollection", features: feats };
  }
  function zoneColorExpr() {
    var expr = ["match", ["get", "zone"]];
    info.zones.forEach(function (z) { expr.push(z.zone, z.color); });
    expr.push("#cccccc");
    return expr;
  }
  function metresBetween(a, b) {
    var k = Math.PI / 180, x = (b[0] - a[0]) * k * Math.cos((a[1] + b[1]) * k / 2), y = (b[1] - a[1]) * k;
    return Math.sqrt(x * x + y * y) * 6371008.8;
  }
  function circlePolygon(c, r) {
    var ring = [], k = Math.PI / 180;
    for (var i = 0; i <= 64; i++) {
      var t = 2 * Math.PI * i / 64;
      ring.push([c[0] + r * Math.cos(t) / (6371008.8 * k * Math.cos(c[1] * k)), c[1] + r * Math.sin(t) / (6371008.8 * k)]);
    }
    return ring;
  }

  // -- the map ----------------------------------------------------------------------------------
  function panelPadding() {
    return phone() ? { top: 16, bottom: 60, left: 16, right: 16 } : { top: 16, bottom: 16, left: 330, right: 56 };
  }
  var ext = info.extent; // [minlon, minlat, maxlon, maxlat]
  var padLon = (ext[2] - ext[0]) * 1.5, padLat = (ext[3] - ext[1]) * 1.5;
  var style = { version: 8, sources: {},
                layers: [{ id: "background", type: "background", paint: { "background-color": "#f2f1ee" } }] };
  var map = new maplibregl.Map({
    container: "map", style: style, bounds: [[ext[0], ext[1]], [ext[2], ext[3]]],
    fitBoundsOptions: { padding: panelPadding() },
    // the pan limit leaves room to zoom out to the whole map with the panel beside it
    maxBounds: [[ext[0] - padLon, ext[1] - padLat], [ext[2] + padLon, ext[3] + padLat]],
    maxZoom: 21, attributionControl: false, dragRotate: false, pitchWithRotate: false, touchPitch: false,
    keyboard: true, cooperativeGestures: false, doubleClickZoom: false
  });
  map.touchZoomRotate.disableRotation();
  map.keyboard.disableRotation();
  map.addControl(new maplibregl.NavigationControl({ showCompass: false, visualizePitch: false }), "top-right");
  map.addControl(new maplibregl.ScaleControl({ unit: "metric", maxWidth: 140 }), "bottom-left");
  var GEO = info.georeferenced !== false;
  var attribution = GEO ? [info.attribution || "© OpenStreetMap contributors", "skyroute"]
                        : ["local metres, no geographic reference", "skyroute"];
  map.addControl(new maplibregl.AttributionControl({ compact: false, customAttribution: attribution }), "bottom-right");
  window.skyroute = { map: map, state: state, config: cfg };

  // -- parts: levels.js (altitude and profile), airspace.js (intents, time slider) -------------------
  // each file loaded before this one pushes a function(api) onto window.skyrouteParts; the object it
  // returns may have init(), layers(), loaded(data), request(body, plan) -> error text or null,
  // route(feature or null), problem(error) -> text or null, metrics(properties, addRow) and poll()
  var parts = [];
  function each(name) {
    var args = Array.prototype.slice.call(arguments, 1);
    return parts.map(function (part) { return typeof part[name] === "function" ? part[name].apply(part, args) : undefined; });
  }
  function first(name) {
    var out = each.apply(null, arguments).filter(function (v) { return v !== undefined && v !== null && v !== ""; });
    return out.length ? out[0] : null;
  }

  function addBasemap(bm) {
    if (!bm || !bm.features || !bm.features.length) { return; }
    map.addSource("basemap", { type: "geojson", data: bm });
    var kind = ["get", "kind"];
    map.addLayer({ id: "basemap-water", type: "fill", source: "basemap", filter: ["==", kind, "water"],
                   paint: { "fill-color": "#aad3df" } });
    map.addLayer({ id: "basemap-park", type: "fill", source: "basemap", filter: ["==", kind, "park"],
                   paint: { "fill-color": "#c8facc", "fill-opacity": 0.8 } });
    map.addLayer({ id: "basemap-waterway", type: "line", source: "basemap", filter: ["==", kind, "waterway"],
                   paint: { "line-color": "#aad3df", "line-width": 2 } });
    map.addLayer({ id: "basemap-street-casing", type: "line", source: "basemap", filter: ["==", kind, "street"],
                   layout: { "line-join": "round", "line-cap": "round" },
                   paint: { "line-color": "#cfcac2", "line-width": ["case", ["get", "major"], 9, 5] } });
    map.addLayer({ id: "basemap-street", type: "line", source: "basemap", filter: ["==", kind, "street"],
                   layout: { "line-join": "round", "line-cap": "round" },
                   paint: { "line-color": "#ffffff", "line-width": ["case", ["get", "major"], 7, 3.5] } });
    labelMarkers(bm);
  }
  // names as HTML labels (no glyph server: MapLibre's text layers need one): places always,
  // one label per street name at its longest piece, shown from zoom 16
  var labels = [];
  function labelMarkers(bm) {
    var best = {};
    bm.features.forEach(function (f) {
      var p = f.properties;
      if (p.kind === "place" && p.name) {
        labels.push({ at: f.geometry.coordinates, name: p.name, cls: "basemap-label basemap-place", minZoom: 0 });
      } else if (p.kind === "street" && p.name && f.geometry.type === "LineString") {
        var c = f.geometry.coordinates, len = 0;
        for (var i = 1; i < c.length; i++) { len += metresBetween(c[i - 1], c[i]); }
        if (!best[p.name] || best[p.name].len < len) { best[p.name] = { len: len, at: c[Math.floor(c.length / 2)] }; }
      }
    });
    Object.keys(best).forEach(function (name) {
      if (best[name].len > 40) { labels.push({ at: best[name].at, name: name, cls: "basemap-label basemap-street-name", minZoom: 16 }); }
    });
    labels.forEach(function (l) {
      l.marker = new maplibregl.Marker({ element: el("div", { "class": l.cls, "aria-hidden": "true" }, l.name) })
        .setLngLat(l.at).addTo(map);
    });
    var update = function () {
      var z = map.getZoom(), on = !map.getLayer("basemap-street") || map.getLayoutProperty("basemap-street", "visibility") !== "none";
      labels.forEach(function (l) { l.marker.getElement().hidden = !on || z < l.minZoom; });
    };
    map.on("zoomend", update);
    map.on("styledata", update);
    update();
  }
  function addLayers(buildings, cells, basemap) {
    addBasemap(basemap);
    map.addSource("cells", { type: "geojson", data: cells || EMPTY, tolerance: 0 });
    map.addSource("buildings", { type: "geojson", data: buildings || EMPTY });
    map.addSource("routes", { type: "geojson", data: EMPTY });
    map.addSource("route-risk", { type: "geojson", data: EMPTY });
    map.addSource("zones", { type: "geojson", data: EMPTY });
    map.addSource("draft", { type: "geojson", data: EMPTY });
    var safest = info.zones.length - 1;
    map.addLayer({ id: "cells-fill", type: "fill", source: "cells",
                   paint: { "fill-color": zoneColorExpr(), "fill-antialias": false,
                            "fill-opacity": ["case", ["==", ["get", "zone"], safest], basemap ? 0 : 0.12, 0.45] } });
    map.addLayer({ id: "buildings-fill", type: "fill", source: "buildings",
                   paint: { "fill-color": ["get", "color"], "fill-opacity": 0.92 } });
    map.addLayer({ id: "buildings-line", type: "line", source: "buildings",
                   paint: { "line-color": "#6b6b6b", "line-width": 0.6 } });
    map.addLayer({ id: "buildings-blocking", type: "line", source: "buildings",
                   filter: ["==", ["get", "blocking"], true], paint: { "line-color": "#000000", "line-width": 1.8 } });
    map.addLayer({ id: "zones-fill", type: "fill", source: "zones",
                   paint: { "fill-color": "#d7191c", "fill-opacity": ["case", ["get", "applies"], 0.25, 0.08] } });
    map.addLayer({ id: "zones-line", type: "line", source: "zones",
                   paint: { "line-color": "#d7191c", "line-width": 2, "line-dasharray": [2, 1] } });
    map.addLayer({ id: "draft-line", type: "line", source: "draft",
                   paint: { "line-color": "#7b1fa2", "line-width": 2, "line-dasharray": [1, 1] } });
    map.addLayer({ id: "routes-casing", type: "line", source: "routes",
                   layout: { "line-join": "round", "line-cap": "round" },
                   paint: { "line-color": ["case", ["get", "warning"], "#ff6f00", "#ffffff"], "line-opacity": 0.95,
                            "line-width": ["case", ["get", "selected"], 12, 7] } });
    map.addLayer({ id: "routes-line", type: "line", source: "routes",
                   layout: { "line-join": "round", "line-cap": "round" },
                   paint: { "line-color": ["get", "color"], "line-width": ["case", ["get", "selected"], 6, 3.5] } });
    // the selected route coloured along its length by the risk of each leg (green 0 -> red 1)
    map.addLayer({ id: "routes-risk", type: "line", source: "route-risk",
                   layout: { "line-join": "round", "line-cap": "round" },
                   paint: { "line-width": 6, "line-color": ["interpolate", ["linear"], ["get", "risk"],
                            0, "#1a9850", 0.3, "#91cf60", 0.6, "#fee08b", 0.8, "#fc8d59", 1, "#d73027"] } });
    map.addLayer({ id: "routes-hit", type: "line", source: "routes",
                   paint: { "line-color": "#000000", "line-opacity": 0, "line-width": 18 } });
    each("layers");
  }

  // -- routes: drawing and figures --------------------------------------------------------------
  function warningOf(p) {
    var rp = p.risk_profile || {};
    var riskLimit = rp.risk_warning !== undefined ? rp.risk_warning : 0.6;
    var clearLimit = rp.clearance_warning_m !== undefined ? rp.clearance_warning_m : 5;
    var w = [];
    if (typeof p.peak_risk === "number" && p.peak_risk >= riskLimit) {
      w.push("peak risk " + fmt(p.peak_risk, 2) + " (warning from " + riskLimit + ")");
    }
    var c = typeof p.min_clearance_m === "number" ? p.min_clearance_m : null;
    if (c !== null && c < clearLimit) { w.push("clearance only " + fmt(c, 1, "m") + " (warning below " + clearLimit + " m)"); }
    return w;
  }
  var clearanceMarker = null;
  function drawRoutes() {
    var feats = state.routes.map(function (f, i) {
      return { type: "Feature", geometry: f.geometry,
               properties: { idx: i, color: ROUTE_COLORS[i % ROUTE_COLORS.length], selected: i === state.selected,
                             name: f.properties.name || "route " + (i + 1), length_m: f.properties.length_m,
                             warning: warningOf(f.properties).length > 0 } };
    });
    feats.sort(function (a, b) { return (a.properties.selected ? 1 : 0) - (b.properties.selected ? 1 : 0); });
    var src = map.getSource("routes");
    if (src) { src.setData({ type: "FeatureCollection", features: feats }); }
    var sel = state.routes[state.selected];
    var segs = [];
    if (sel && sel.properties.risk_profile) {
      var c = sel.geometry.coordinates, r = sel.properties.risk_profile.segment_peak_risk || [];
      for (var i = 0; i + 1 < c.length && i < r.length; i++) {
        segs.push({ type: "Feature", properties: { risk: r[i], i: i },
                    geometry: { type: "LineString", coordinates: [c[i], c[i + 1]] } });
      }
    }
    if (map.getSource("route-risk")) { map.getSource("route-risk").setData({ type: "FeatureCollection", features: segs }); }
    if (clearanceMarker) { clearanceMarker.remove(); clearanceMarker = null; }
    var at = sel && sel.properties.risk_profile && sel.properties.risk_profile.min_clearance_lonlat;
    if (at && typeof sel.properties.min_clearance_m === "number") {
      var node = el("div", { "class": "clearance-marker", id: "clearance-marker", role: "img",
                             "aria-label": "smallest clearance " + fmt(sel.properties.min_clearance_m, 1, "m") },
                    "↔ " + fmt(sel.properties.min_clearance_m, 1, "m"));
      clearanceMarker = new maplibregl.Marker({ element: node, anchor: "bottom" }).setLngLat(at).addTo(map);
    }
    var list = $("route-list");
    clear(list);
    if (!SERVICE) {
      state.routes.forEach(function (f, i) {
        var li = el("li", { "class": i === state.selected ? "route-item selected" : "route-item", "data-i": String(i),
                            tabindex: "0", role: "button", "aria-pressed": i === state.selected ? "true" : "false" });
        var sw = el("span", { "class": "sw" });
        sw.style.background = ROUTE_COLORS[i % ROUTE_COLORS.length];
        li.appendChild(sw);
        li.appendChild(document.createTextNode(f.properties.name || "route " + (i + 1)));
        li.addEventListener("click", function () { selectRoute(i); });
        li.addEventListener("keydown", function (ev) {
          if (ev.key === "Enter" || ev.key === " ") { ev.preventDefault(); selectRoute(i); }
        });
        list.appendChild(li);
      });
    }
    showMetrics();
  }
  function selectRoute(i) {
    state.selected = i;
    drawRoutes();
    each("route", state.routes[i] || null);
    document.body.dataset.selected = String(i);
  }
  var METRICS = [
    ["length_m", "length", 1, "m"], ["peak_risk", "peak risk", 2, ""],
    ["cumulative_risk", "risk exposure", 2, "risk·m"], ["min_clearance_m", "clearance", 1, "m"],
    ["flight_time_s", "flight time", 0, "s"], ["planning_time_s", "planning time", 2, "s"],
    ["waypoints", "waypoints", 0, ""]
  ];
  function showMetrics() {
    var body = $("metrics").tBodies[0];
    clear(body);
    var f = state.routes[state.selected];
    $("downloads").hidden = !f || (!SERVICE && !Object.keys(f.exports || {}).length && false);
    $("summary").textContent = "";
    state.warning = false;
    document.body.dataset.routeWarning = "0";
    if (!f) { return; }
    var p = f.properties;
    var warn = warningOf(p);
    state.warning = warn.length > 0;
    document.body.dataset.routeWarning = state.warning ? "1" : "0";
    if (p.touches_obstacle) {
      setStatus("this route failed the safety check against the map's buildings and no-fly zones" +
                (p.safety ? " (" + p.safety + ")" : "") + ": it is not safe to fly, and no file is offered", "error");
      $("downloads").hidden = true;
    }
    if (!SERVICE && state.routes.length > 1) {
      var name = el("tr");
      name.appendChild(el("td", null, "route"));
      name.appendChild(el("td", { "data-key": "name" }, p.name || "route " + (state.selected + 1)));
      body.appendChild(name);
    }
    METRICS.forEach(function (m) {
      if (!(m[0] in p)) { return; }
      var v = p[m[0]];
      var bad = (m[0] === "peak_risk" || m[0] === "min_clearance_m") && warn.some(function (w) {
        return w.indexOf(m[0] === "peak_risk" ? "peak risk" : "clearance") === 0;
      });
      var tr = el("tr", bad ? { "class": "warn" } : null);
      tr.appendChild(el("td", null, m[1]));
      tr.appendChild(el("td", { "data-key": m[0] }, typeof v === "number" ? fmt(v, m[2], m[3]) : v));
      body.appendChild(tr);
    });
    each("metrics", p, function (label, key, text) {
      var tr = el("tr");
      tr.appendChild(el("td", null, label));
      tr.appendChild(el("td", { "data-key": key }, text));
      body.appendChild(tr);
    });
    $("summary").textContent = fmt(p.length_m, 0, "m") + " · risk " + fmt(p.peak_risk, 2) +
      " · clearance " + fmt(p.min_clearance_m, 1, "m") + (state.warning ? " · ⚠" : "");
    $("summary").className = state.warning ? "warn" : "";
  }

  // -- the plan: points, markers, options ---------------------------------------------------------
  var LABEL = { A: "A", B: "B" };
  function pointName(kind, i) { return kind === "via" ? "via " + (i + 1) : LABEL[kind]; }
  function makeMarker(kind, i, lngLat) {
    var text = kind === "via" ? String(i + 1) : kind;
    var node = el("div", { "class": "marker marker-" + (kind === "via" ? "via" : kind === "A" ? "start" : "goal"),
                           role: "img", "aria-label": pointName(kind, i),
                           title: pointName(kind, i) + " (drag to move)" }, text);
    var mk = new maplibregl.Marker({ element: node, draggable: true }).setLngLat(lngLat).addTo(map);
    mk.on("dragend", function () {
      var p = mk.getLngLat();
      if (kind === "via") { state.plan.vias[mk._skyIndex] = [p.lng, p.lat]; } else { state.plan[kind] = [p.lng, p.lat]; }
      plan();
    });
    mk._skyIndex = i;
    return mk;
  }
  function syncMarkers() {
    ["A", "B"].forEach(function (k) {
      var p = state.plan[k];
      if (!p) { if (state.markers[k]) { state.markers[k].remove(); state.markers[k] = null; } return; }
      if (state.markers[k]) { state.markers[k].setLngLat(p); } else { state.markers[k] = makeMarker(k, 0, p); }
    });
    state.markers.vias.forEach(function (m) { m.remove(); });
    state.markers.vias = state.plan.vias.map(function (p, i) { return makeMarker("via", i, p); });
    var list = $("via-list");
    clear(list);
    state.plan.vias.forEach(function (p, i) {
      var li = el("li", null, "via " + (i + 1) + " ");
      var b = el("button", { type: "button", "class": "remove-via", "aria-label": "remove via " + (i + 1) }, "remove");
      b.addEventListener("click", function () { state.plan.vias.splice(i, 1); syncMarkers(); plan(); });
      li.appendChild(b);
      list.appendChild(li);
    });
    $("swap").disabled = !(state.plan.A && state.plan.B);
  }
  function setMode(mode) {
    state.mode = mode;
    Array.prototype.forEach.call(document.querySelectorAll("#modes button"), function (b) {
      b.setAttribute("aria-pressed", b.getAttribute("data-mode") === mode ? "true" : "false");
    });
    document.body.dataset.mode = mode || "";
  }
  function readOptions() {
    // the options of the plan, checked: an input out of range is named, nothing is planned
    var out = {}, errors = [];
    [["snap", "snap_m"], ["risk-weight", "risk_weight"]].forEach(function (pair) {
      var input = $(pair[0]), v = parseFloat(input.value), lim = LIMITS[pair[0]];
      var ok = input.value !== "" && isFinite(v) && v >= lim[0] && v <= lim[1];
      input.setAttribute("aria-invalid", ok ? "false" : "true");
      if (!ok) {
        errors.push((pair[0] === "snap" ? "snap" : "risk weight") + " must be a number from " + lim[0] + " to " +
                    lim[1] + ", got '" + input.value + "'");
      } else if (!(pair[1] === "snap_m" && v === 0)) { out[pair[1]] = v; }
    });
    return { options: out, errors: errors };
  }
  function routeBody(p) {
    var body = { from: p.A, to: p.B };
    if (p.vias.length) { body.via = p.vias.slice(); }
    Object.keys(p.options).forEach(function (k) { body[k] = p.options[k]; });
    return body;
  }
  function snapWords(points) {
    // "B is inside a building: moved to the nearest open air 10 m east"
    return (points || []).filter(function (q) { return q.moved_m >= 0.5; }).map(function (q) {
      return q.label + " was inside a building or too close to one: moved to the nearest open air " +
        fmt(q.moved_m, 0, "m") + (q.moved_toward ? " " + q.moved_toward : "");
    });
  }
  function setRoute(route) {
    state.plan.route = route;
    state.routes = route ? [route] : [];
    state.selected = route ? 0 : -1;
    drawRoutes();
    each("route", route);
  }
  function plan(force) {
    // force: plan again even when the request is the one the route shown answers (the zones changed)
    if (!state.plan.A || !state.plan.B) { setRoute(null); return; }
    var opt = readOptions();
    if (opt.errors.length) { setStatus(opt.errors.join("; "), "error"); document.body.dataset.routeStatus = "invalid"; return; }
    state.plan.options = opt.options;
    if (metresBetween(state.plan.A, state.plan.B) < 1 && !state.plan.vias.length) {
      setStatus("A and B are the same place: move B", "error");
      document.body.dataset.routeStatus = "same-point";
      return;
    }
    var asked = JSON.parse(JSON.stringify({ A: state.plan.A, B: state.plan.B, vias: state.plan.vias, options: state.plan.options }));
    var body = routeBody(asked);
    var refused = first("request", body, asked);
    if (refused) { setStatus(refused, "error"); document.body.dataset.routeStatus = "invalid"; return; }
    var shown = state.plan.route && state.plan.route.request;
    if (force !== true && shown && JSON.stringify(shown) === JSON.stringify(body) && document.body.dataset.planning !== "1") {
      return; // the route shown already answers exactly this (an option's change event after Enter)
    }
    var ticket = ++state.planning;
    setStatus("planning…", "busy");
    document.body.dataset.planning = "1";
    call("POST", "/routes", body).then(function (route) {
      route.request = body; // the request this route answers (what the plan state describes)
      if (ticket !== state.planning) { return; } // a newer request is on its way
      document.body.dataset.planning = "0";
      // the markers move to the points the route uses (a point snapped out of a building)
      var pts = route.properties.points || [];
      if (pts.length) {
        state.plan.A = pts[0].used; state.plan.B = pts[pts.length - 1].used;
        state.plan.vias = pts.slice(1, -1).map(function (q) { return q.used; });
      }
      state.lastGood = JSON.parse(JSON.stringify({ A: state.plan.A, B: state.plan.B, vias: state.plan.vias }));
      syncMarkers();
      route.properties.name = route.properties.name || "route";
      if (route.properties.airspace_version !== state.airspace) { loadZones(); }
      setRoute(route);
      var notes = snapWords(pts), warn = warningOf(route.properties);
      var zones = route.properties.zones_applied || [];
      var text = (notes.length ? notes.join("; ") + ". " : "") +
        (warn.length ? "Careful: " + warn.join(", ") + ". The route is verified, but it flies close to hazards"
                     : "Route planned and verified against the buildings" +
                       (zones.length ? " and " + zones.length + " no-fly zone(s)" : ""));
      var more = each("said", route).filter(Boolean);
      if (more.length) { text += ". " + more.join(". "); }
      setStatus(text, warn.length ? "warn" : "ok");
      document.body.dataset.routeStatus = "200";
    }).catch(function (err) {
      if (ticket !== state.planning) { return; }
      document.body.dataset.planning = "0";
      // a failed plan keeps the last good one: the points go back, the route stays
      var keep = state.plan.route ? " (the previous route is kept)" : "";
      if (state.lastGood) {
        state.plan.A = state.lastGood.A; state.plan.B = state.lastGood.B; state.plan.vias = state.lastGood.vias.slice();
        syncMarkers();
      } else if (state.plan.B) { setMode("B"); }
      var said = err.status ? first("problem", err) : null;
      setStatus(err.status ? (said || err.message) + keep : "the service cannot be reached: " + err.message, "error");
      document.body.dataset.routeStatus = String(err.status || "network");
    });
  }
  function placePoint(p) {
    if (state.mode === "via") {
      state.plan.vias.push(p);
    } else if (state.mode === "A" || state.mode === "B") {
      state.plan[state.mode] = p;
    } else { return; }
    if (state.mode === "A" && !state.plan.B) { setMode("B"); setStatus("now " + TAP.toLowerCase() + " the goal (B)"); }
    else if (state.mode === "B") { setMode(null); }
    syncMarkers();
    plan();
  }
  function swap() {
    var a = state.plan.A;
    state.plan.A = state.plan.B; state.plan.B = a;
    state.plan.vias.reverse();
    syncMarkers();
    plan();
  }
  function clearPlan() {
    state.plan.A = state.plan.B = null; state.plan.vias = []; state.lastGood = null;
    syncMarkers();
    setRoute(null);
    setMode("A");
    setStatus("");
  }

  // -- downloads: the plan's route, never a new plan ------------------------------------------------
  var MEDIA = { geojson: "application/geo+json", plan: "application/json",
                kml: "application/vnd.google-earth.kml+xml", gpx: "application/gpx+xml" };
  function slug(s) { return String(s).toLowerCase().replace(/[^a-z0-9.]+/g, "-").replace(/^-+|-+$/g, "") || "map"; }
  function fileName(format) {
    var pts = (state.plan.route && state.plan.route.properties.points) || [];
    var f = state.routes[state.selected];
    var stem = slug(info.id);
    if (SERVICE && pts.length >= 2) {
      var ll = function (q) { return q.used[1].toFixed(4) + "_" + q.used[0].toFixed(4); };
      stem += "-A" + ll(pts[0]) + (pts.length > 2 ? "-via" + (pts.length - 2) : "") + "-B" + ll(pts[pts.length - 1]);
    } else if (f) {
      stem += "-" + slug(f.properties.name || "route");
    }
    return stem + "." + format;
  }
  function saveText(text, format) {
    var blob = new Blob([text], { type: MEDIA[format] });
    var a = el("a", { href: URL.createObjectURL(blob), download: fileName(format) });
    document.body.appendChild(a);
    a.click();
    setTimeout(function () { URL.revokeObjectURL(a.href); a.remove(); }, 0);
  }
  function download(format) {
    var f = state.routes[state.selected];
    if (!f) { return; }
    var feature = { type: "Feature", properties: f.properties, geometry: f.geometry };
    if (!SERVICE) {
      var text = (f.exports || {})[format];
      if (!text && format === "geojson") { text = JSON.stringify(feature); }
      if (text) { saveText(text, format); } else { setStatus("this file holds no " + format + " export", "error"); }
      return;
    }
    if (format === "geojson") { saveText(JSON.stringify(feature, null, 1), format); return; }
    fetch(apiUrl("/routes:export?format=" + format), { method: "POST", headers: headers(), body: JSON.stringify(feature) })
      .then(function (resp) {
        if (!resp.ok) { return resp.json().then(function (b) { throw new Error(problemText(resp, b)); }); }
        return resp.text();
      })
      .then(function (text) { saveText(text, format); })
      .catch(function (err) { setStatus("the file was not made: " + err.message, "error"); });
  }

  // -- zones: drawn, uploaded, deleted; other clients' zones appear by polling ----------------------
  function loadZones() {
    if (!SERVICE) { return Promise.resolve(); }
    return call("GET", "/zones").then(function (fc) {
      var changed = fc.version !== state.airspace;
      state.airspace = fc.version;
      state.zones = fc;
      if (map.getSource("zones")) { map.getSource("zones").setData(fc); }
      document.body.dataset.zones = String(fc.features.length);
      // the list is drawn again only when what it shows changed: a poll never replaces a button
      // under the pointer or the keyboard focus
      var key = JSON.stringify(fc.features.map(function (f) {
        var q = f.properties; return [q.id, q.name, q.applies];
      }));
      if (key !== state.zoneListKey) { state.zoneListKey = key; listZones(); }
      return changed;
    }).catch(function () { document.body.dataset.zones = "none"; $("zones-section").hidden = true; return false; });
  }
  function pollZones() {
    loadZones().then(function (changed) {
      var r = state.plan.route;
      if (changed && r && r.properties.airspace_version !== state.airspace) { plan(true); }
    }).then(function () { return Promise.all(each("poll")); })
      .finally(function () { setTimeout(pollZones, ZONES_POLL_MS); });
  }
  function listZones() {
    var ul = $("zone-list");
    clear(ul);
    state.zones.features.forEach(function (f) {
      var p = f.properties;
      var li = el("li", { "data-zone": String(p.id) });
      li.appendChild(el("span", null, String(p.name || p.id) + (p.applies === false ? " (not now)" : "")));
      var b = el("button", { type: "button", "class": "delete-zone", "aria-label": "delete zone " + String(p.name || p.id) }, "delete");
      b.addEventListener("click", function () {
        call("DELETE", "/zones/" + encodeURIComponent(p.id)).then(function () { return loadZones(); }).then(function () { plan(true); })
          .catch(function (err) { setStatus(err.message, "error"); });
      });
      li.appendChild(b);
      ul.appendChild(li);
    });
  }
  function zoneProps() {
    var p = { name: $("zone-name").value.trim() || "zone" };
    p.id = slug(p.name) + "-" + Date.now().toString(36);
    var lo = $("zone-lower").value, up = $("zone-upper").value, s = $("zone-start").value, e = $("zone-end").value;
    if (lo !== "") { p.lower_m = parseFloat(lo); }
    if (up !== "") { p.upper_m = parseFloat(up); }
    if (s) { p.start = new Date(s).toISOString(); }
    if (e) { p.end = new Date(e).toISOString(); }
    return p;
  }
  function postZones(doc) {
    setStatus("adding the zone…", "busy");
    return call("POST", "/zones", doc).then(function (out) {
      setStatus("zone added: " + out.zones.map(function (z) { return z.properties.name || z.id; }).join(", "), "ok");
      return loadZones();
    }).then(function () { plan(true); }).catch(function (err) { setStatus("the zone was not added: " + err.message, "error"); });
  }
  function startDraw(kind) {
    state.draw = { kind: kind, pts: [] };
    setMode(null);
    $("zone-finish").hidden = kind !== "polygon";
    setStatus(kind === "polygon" ? TAP + " the corners of the zone, then press Finish"
                                 : TAP + " the centre of the circle (radius from the field)", "busy");
  }
  function drawDraft() {
    var d = state.draw, pts = d ? d.pts : [];
    var geom = pts.length > 1 ? { type: "LineString", coordinates: pts.concat([pts[0]]) } : null;
    map.getSource("draft").setData(geom ? { type: "FeatureCollection", features: [{ type: "Feature", properties: {}, geometry: geom }] } : EMPTY);
  }
  function drawClick(p) {
    var d = state.draw;
    if (d.kind === "circle") {
      var r = parseFloat($("zone-radius").value);
      if (!(r > 0)) { setStatus("radius must be a number above 0 m", "error"); return; }
      var props = zoneProps();
      props.radius_m = r;
      state.draw = null;
      postZones({ type: "Feature", properties: props, geometry: { type: "Point", coordinates: p } });
      return;
    }
    d.pts.push(p);
    drawDraft();
  }
  function finishPolygon() {
    var d = state.draw;
    if (!d || d.pts.length < 3) { setStatus("a zone needs at least 3 corners", "error"); return; }
    var ring = d.pts.concat([d.pts[0]]);
    state.draw = null;
    drawDraft();
    $("zone-finish").hidden = true;
    postZones({ type: "Feature", properties: zoneProps(), geometry: { type: "Polygon", coordinates: [ring] } });
  }
  function uploadZones(file) {
    file.text().then(function (text) {
      var doc;
      try { doc = JSON.parse(text); } catch (e) { setStatus(file.name + " is not a JSON zone file (GeoJSON, ED-269 or ED-318)", "error"); return; }
      postZones(doc);
    });
  }

  // -- panel: layers, legend, collapse --------------------------------------------------------------
  var LAYER_GROUPS = {
    basemap: ["basemap-water", "basemap-park", "basemap-waterway", "basemap-street-casing", "basemap-street"],
    cells: ["cells-fill"], buildings: ["buildings-fill", "buildings-line", "buildings-blocking"],
    routes: ["routes-casing", "routes-line", "routes-risk", "routes-hit"]
  };
  function buildToggles() {
    var box = $("layer-toggles");
    Object.keys(LAYER_GROUPS).forEach(function (name) {
      if (name === "cells" && !HAS_CELLS) { return; }
      var input = el("input", { type: "checkbox", id: "toggle-" + name });
      input.checked = true;
      input.addEventListener("change", function () {
        LAYER_GROUPS[name].forEach(function (id) {
          if (map.getLayer(id)) { map.setLayoutProperty(id, "visibility", input.checked ? "visible" : "none"); }
        });
      });
      var label = el("label", { "class": "row", "for": "toggle-" + name });
      label.appendChild(input);
      label.appendChild(document.createTextNode(" " + name));
      box.appendChild(label);
    });
  }
  function legendRow(color, text, outline) {
    var row = el("div", { "class": "row" });
    var sw = el("span", { "class": outline ? "sw outline" : "sw" });
    if (color) { sw.style.background = color; }
    row.appendChild(sw);
    row.appendChild(document.createTextNode(text));
    return row;
  }
  function buildLegend() {
    var box = $("legend");
    box.appendChild(el("h3", null, "Buildings (height)"));
    (info.height_legend || []).forEach(function (e) { box.appendChild(legendRow(e.color, e.label)); });
    box.appendChild(legendRow(null, "blocks the flight level (" + fmt(info.altitude_m, 0, "m") + ")", true));
    if (HAS_CELLS) {
      box.appendChild(el("h3", null, "Cells (zone, risk)"));
      info.zones.forEach(function (z) { box.appendChild(legendRow(z.color, z.label + " · " + z.count.toLocaleString("en") + " cells")); });
    }
    if (info.cells_note) { box.appendChild(el("p", { "class": "note" }, info.cells_note)); }
    if (SERVICE) {
      box.appendChild(el("h3", null, "No-fly zones"));
      box.appendChild(legendRow("#d7191c", "zone held by the service (routes avoid it)"));
    }
    box.appendChild(el("h3", null, "Route (risk along it)"));
    box.appendChild(legendRow("#1a9850", "low risk"));
    box.appendChild(legendRow("#fee08b", "risk 0.6 (warning from here)"));
    box.appendChild(legendRow("#d73027", "risk 1 (next to a building)"));
    box.appendChild(legendRow("#ff6f00", "orange casing: peak risk ≥ 0.6 or clearance < 5 m"));
  }
  function setPanel(open) {
    document.body.classList.toggle("panel-closed", !open);
    $("panel-toggle").setAttribute("aria-expanded", open ? "true" : "false");
    $("panel-toggle").textContent = open ? "Hide" : "Panel";
    setTimeout(function () { map.resize(); }, 0);
  }

  // -- tooltips: follow the mouse; on a touch screen a tap shows one, the next tap closes it ---------
  var tip = $("tooltip");
  function tooltipLines(f) {
    var p = f.properties;
    if (f.layer.id === "routes-hit") { return [String(p.name || "route"), "length " + fmt(p.length_m, 1, "m")]; }
    if (f.layer.id === "buildings-fill") {
      var lines = [p.name ? String(p.name) : "building" + (p.id ? " " + String(p.id) : "")];
      lines.push(p.height_m !== null && p.height_m !== undefined ? "height " + fmt(p.height_m, 1, "m")
                 : "height " + (p.height_note || "unknown"));
      lines.push(p.blocking ? "blocks the flight level" : "below the flight level");
      return lines;
    }
    if (f.layer.id === "zones-fill") {
      return ["no-fly zone " + String(p.name || p.id), String(p.restriction) + ", " + String(p.time),
              p.applies ? "applies now: routes avoid it" : "does not apply now"];
    }
    if (f.layer.id === "cells-fill") {
      var z = info.zones[p.zone];
      return ["cell " + fmt(p.size_m, 1, "m") + " wide", "zone " + (z ? z.label : p.zone)];
    }
    return null;
  }
  function showTip(e) {
    var ids = ["routes-hit", "zones-fill", "buildings-fill", "cells-fill"].filter(function (id) { return map.getLayer(id); });
    var feats = map.queryRenderedFeatures(e.point, { layers: ids });
    var lines = feats.length ? tooltipLines(feats[0]) : null;
    if (!lines) { tip.hidden = true; return false; }
    clear(tip);
    lines.forEach(function (t, i) { tip.appendChild(el(i === 0 ? "strong" : "div", null, t)); });
    tip.hidden = false;
    var r = map.getContainer().getBoundingClientRect();
    var x = r.left + e.point.x + 14, y = r.top + e.point.y + 14;
    var w = tip.offsetWidth, h = tip.offsetHeight;
    if (x + w > window.innerWidth - 4) { x = Math.max(4, r.left + e.point.x - w - 14); }
    if (y + h > window.innerHeight - 4) { y = Math.max(4, r.top + e.point.y - h - 14); }
    tip.style.left = x + "px";
    tip.style.top = y + "px";
    return true;
  }
  function onMove(e) {
    if (GEO) { $("coords").textContent = "lon " + e.lngLat.lng.toFixed(6) + ", lat " + e.lngLat.lat.toFixed(6); }
    if (TOUCH_TIP) { return; }
    var hits = map.getLayer("routes-hit") ? map.queryRenderedFeatures(e.point, { layers: ["routes-hit"] }) : [];
    map.getCanvas().style.cursor = hits.length && !SERVICE ? "pointer" : state.draw || state.mode ? "crosshair" : "";
    showTip(e);
  }
  var TOUCH_TIP = touch();

  // -- events ---------------------------------------------------------------------------------------
  function onClick(e) {
    if (TOUCH_TIP && !tip.hidden) { tip.hidden = true; if (!SERVICE || !state.mode) { return; } }
    var p = [e.lngLat.lng, e.lngLat.lat];
    if (SERVICE && state.draw) { drawClick(p); return; }
    if (!SERVICE) {
      var hits = map.getLayer("routes-hit") ? map.queryRenderedFeatures(e.point, { layers: ["routes-hit"] }) : [];
      if (hits.length) { selectRoute(hits[0].properties.idx); return; }
      if (TOUCH_TIP) { showTip(e); }
      return;
    }
    if (state.mode) { placePoint(p); return; }
    if (TOUCH_TIP) { showTip(e); }
  }
  function onKey(ev) {
    // keyboard planning: a / b put A / B at the map centre, v adds a via there
    if (!SERVICE || ev.target.tagName === "INPUT") { return; }
    var c = map.getCenter(), p = [c.lng, c.lat];
    var key = ev.key.toLowerCase();
    if (key === "a" || key === "s") { state.plan.A = p; syncMarkers(); plan(); }
    if (key === "b" || key === "g") { state.plan.B = p; syncMarkers(); plan(); }
    if (key === "v") { state.plan.vias.push(p); syncMarkers(); plan(); }
  }

  function init() {
    var facts = [];
    if (info.altitude_m) { facts.push("flight altitude " + fmt(info.altitude_m, 0, "m")); }
    if (HAS_CELLS) { facts.push(info.leaves.count.toLocaleString("en") + " cells"); }
    facts.push(info.buildings.toLocaleString("en") + " buildings");
    if (!GEO) { facts.push("local metres (no geographic reference)"); }
    $("subtitle").textContent = facts.join(" · ");
    if (SERVICE) { $("title").textContent = prettyName(info.name); document.title = prettyName(info.name) + " – skyroute"; }
    if (SERVICE && cfg.apiKeyRequired) { $("api-key-row").hidden = false; }
    $("hint").textContent = SERVICE
      ? TAP + " the map to place A (start), then B (goal); drag the markers to move them. Use 'Place A', " +
        "'Place B' or 'Add via' to re-place a point, 'Swap' to fly back." +
        (touch() ? "" : " Keys: arrows pan, + / − zoom, a / b / v put A, B or a via at the map centre.")
      : TAP + " a route (on the map or in the list) to see its figures." + (touch() ? "" : " Keys: arrows pan, + / − zoom.") +
        " Planning new routes needs the service: skyroute serve.";
    ["route-options", "modes", "zones-section", "via-section"].forEach(function (id) { $(id).hidden = !SERVICE; });
    $("altitude").textContent = info.altitude_m ? fmt(info.altitude_m, 0, "m") : "–";
    // hook for flight levels (issue 24): a map whose info lists levels shows them; planning stays at the map's altitude
    if (info.levels && info.levels.length) { $("altitude").textContent = info.levels.map(function (l) { return fmt(l, 0, "m"); }).join(" / "); }
    var api = { map: map, state: state, config: cfg, info: info, service: SERVICE, tap: TAP, $: $, el: el,
                clear: clear, fmt: fmt, setStatus: setStatus, call: call, apiUrl: apiUrl, plan: function () { plan(); },
                layerGroups: LAYER_GROUPS, legendRow: legendRow, circlePolygon: circlePolygon,
                metresBetween: metresBetween, touch: touch, phone: phone, empty: EMPTY };
    parts = (window.skyrouteParts || []).map(function (make) { return make(api) || {}; });
    each("init");
    buildToggles();
    buildLegend();
    $("panel-toggle").addEventListener("click", function () { setPanel(document.body.classList.contains("panel-closed")); });
    if (phone()) { setPanel(false); }
    $("clear").addEventListener("click", clearPlan);
    $("swap").addEventListener("click", swap);
    Array.prototype.forEach.call(document.querySelectorAll("#modes button"), function (b) {
      b.addEventListener("click", function () {
        var m = b.getAttribute("data-mode");
        state.draw = null;
        setMode(state.mode === m ? null : m);
        if (state.mode) { setStatus(TAP + " the map to " + (m === "via" ? "add a via point" : "place " + m)); }
      });
    });
    ["snap", "risk-weight"].forEach(function (id) {
      $(id).addEventListener("change", plan);
      $(id).addEventListener("keydown", function (ev) { if (ev.key === "Enter") { ev.preventDefault(); plan(); } });
    });
    Array.prototype.forEach.call(document.querySelectorAll("#downloads button"), function (b) {
      b.addEventListener("click", function () { download(b.getAttribute("data-format")); });
    });
    $("zone-polygon").addEventListener("click", function () { startDraw("polygon"); });
    $("zone-circle").addEventListener("click", function () { startDraw("circle"); });
    $("zone-finish").addEventListener("click", finishPolygon);
    $("zone-file").addEventListener("change", function () {
      if (this.files && this.files[0]) { uploadZones(this.files[0]); this.value = ""; }
    });
    setMode(SERVICE ? "A" : null);
    syncMarkers();
    map.on("click", onClick);
    map.on("mousemove", onMove);
    map.on("mouseout", function () { if (!TOUCH_TIP) { tip.hidden = true; } });
    map.on("movestart", function () { if (TOUCH_TIP) { tip.hidden = true; } });
    map.getContainer().addEventListener("keydown", onKey);
  }

  function loadData() {
    if (!SERVICE) {
      var l = cfg.layers[info.id];
      return Promise.resolve([l.buildings, l.cells ? cellsFromCompact(l.cells) : null, l.basemap || null]);
    }
    return Promise.all([call("GET", "/buildings"), call("GET", "/cells?format=compact").then(cellsFromCompact),
                        call("GET", "/basemap").catch(function () { return null; })]);
  }

  init();
  map.on("load", function () {
    map.setMinZoom(Math.max(0, map.getZoom() - 3));
    loadData().then(function (data) {
      addLayers(data[0], data[1], data[2]);
      document.body.dataset.basemap = String(data[2] && data[2].features ? data[2].features.length : 0);
      if (!SERVICE) {
        state.routes = cfg.routes || [];
        state.selected = state.routes.length ? 0 : -1;
      }
      drawRoutes();
      if (!SERVICE) { each("route", state.routes[state.selected] || null); }
      each("loaded", { buildings: data[0], basemap: data[2] });
      return loadZones();
    }).then(function () {
      if (SERVICE) { setTimeout(pollZones, ZONES_POLL_MS); }
      map.once("idle", function () { document.body.dataset.ready = "1"; });
    }).catch(function (err) {
      setStatus("could not load the map layers: " + err.message, "error");
      document.body.dataset.ready = "error";
    });
  });
})();
