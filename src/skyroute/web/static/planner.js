/* skyroute web planner: MapLibre GL JS map of buildings, risk cells and routes.
 *
 * Plain JavaScript, no build step. Reads its configuration from the JSON block
 * #skyroute-data. Mode "service": layers come from the /v1 API and clicking the
 * map plans routes; mode "file" (skyroute view): everything is inlined and the
 * routes are the ones written into the file. Every map property reaches the page
 * through textContent, never as markup. No request ever leaves the page's origin.
 */
(function () {
  "use strict";

  var cfg = JSON.parse(document.getElementById("skyroute-data").textContent);
  var SERVICE = cfg.mode === "service";
  var HAS_CELLS = SERVICE || Boolean(cfg.layers && cfg.layers[cfg.maps[0].id].cells);
  var ROUTE_COLORS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"];
  var EMPTY = { type: "FeatureCollection", features: [] };

  var state = {
    info: null, start: null, goal: null, startMarker: null, goalMarker: null,
    routes: [], selected: -1, planning: 0, airspace: null, layersOn: { cells: true, buildings: true, routes: true }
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
    var text = v !== 0 && Math.abs(v) < Math.pow(10, -digits) ? v.toExponential(1) : v.toFixed(digits);
    return text + (unit ? " " + unit : "");
  }
  function setStatus(text, kind) {
    var s = $("status");
    s.textContent = text || "";
    s.className = kind || "";
  }

  // -- API ------------------------------------------------------------------------------------
  function headers(extra) {
    var h = { "Content-Type": "application/json" };
    var key = $("api-key").value;
    if (key) { h["X-API-Key"] = key; }
    return Object.assign(h, extra || {});
  }
  function apiUrl(path) { return cfg.api + "/maps/" + encodeURIComponent(state.info.id) + path; }
  function problemText(resp, body) {
    if (body && typeof body === "object" && body.detail) { return body.detail; }
    return "the service answered " + resp.status;
  }
  function getJson(path) {
    return fetch(apiUrl(path), { headers: headers() }).then(function (resp) {
      return resp.json().then(function (body) {
        if (!resp.ok) { throw new Error(problemText(resp, body)); }
        return body;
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
  function zoneColorExpr(info) {
    var expr = ["match", ["get", "zone"]];
    info.zones.forEach(function (z) { expr.push(z.zone, z.color); });
    expr.push("#cccccc");
    return expr;
  }

  // -- the map ----------------------------------------------------------------------------------
  function phone() { return window.matchMedia("(max-width: 640px)").matches; }
  function panelPadding() {
    // keep the map's extent clear of the panel (left on desktops, a bottom bar on phones)
    return phone() ? { top: 16, bottom: 60, left: 16, right: 16 } : { top: 16, bottom: 16, left: 330, right: 56 };
  }
  var info = cfg.maps[0];
  state.info = info;
  var ext = info.extent; // [minlon, minlat, maxlon, maxlat]
  var padLon = (ext[2] - ext[0]) * 0.5, padLat = (ext[3] - ext[1]) * 0.5;
  var style = {
    version: 8,
    sources: {},
    layers: [{ id: "background", type: "background", paint: { "background-color": "#f2f1ee" } }]
  };
  var map = new maplibregl.Map({
    container: "map",
    style: style,
    bounds: [[ext[0], ext[1]], [ext[2], ext[3]]],
    fitBoundsOptions: { padding: panelPadding() },
    maxBounds: [[ext[0] - padLon, ext[1] - padLat], [ext[2] + padLon, ext[3] + padLat]],
    maxZoom: 21,
    attributionControl: false,
    dragRotate: false,
    pitchWithRotate: false,
    touchPitch: false,
    keyboard: true,
    cooperativeGestures: false
  });
  map.touchZoomRotate.disableRotation();
  map.keyboard.disableRotation();
  map.addControl(new maplibregl.NavigationControl({ showCompass: false, visualizePitch: false }), "top-right");
  map.addControl(new maplibregl.ScaleControl({ unit: "metric", maxWidth: 140 }), "bottom-left");
  var GEO = info.georeferenced !== false;
  var attribution = GEO ? [info.attribution || "© OpenStreetMap contributors", "skyroute"]
                        : ["local metres, no geographic reference", "skyroute"];
  map.addControl(new maplibregl.AttributionControl({ compact: false, customAttribution: attribution }),
                 "bottom-right");
  window.skyroute = { map: map, state: state, config: cfg };

  function addLayers(buildings, cells) {
    map.addSource("cells", { type: "geojson", data: cells || EMPTY, tolerance: 0 });
    map.addSource("buildings", { type: "geojson", data: buildings || EMPTY });
    map.addSource("routes", { type: "geojson", data: EMPTY });
    map.addSource("zones", { type: "geojson", data: EMPTY });
    // cells: filled squares, no outline and no antialiasing, so merged areas show no hairlines
    map.addLayer({ id: "cells-fill", type: "fill", source: "cells",
                   paint: { "fill-color": zoneColorExpr(info), "fill-antialias": false,
                            // the safest zone is most of the map: keep it faint so the hazards stand out
                            "fill-opacity": ["case", ["==", ["get", "zone"], info.zones.length - 1], 0.12, 0.55] } });
    map.addLayer({ id: "buildings-fill", type: "fill", source: "buildings",
                   paint: { "fill-color": ["get", "color"], "fill-opacity": 0.92 } });
    map.addLayer({ id: "buildings-line", type: "line", source: "buildings",
                   paint: { "line-color": "#6b6b6b", "line-width": 0.6 } });
    map.addLayer({ id: "buildings-blocking", type: "line", source: "buildings",
                   filter: ["==", ["get", "blocking"], true],
                   paint: { "line-color": "#000000", "line-width": 1.8 } });
    map.addLayer({ id: "zones-fill", type: "fill", source: "zones",
                   paint: { "fill-color": "#d7191c", "fill-opacity": 0.25 } });
    map.addLayer({ id: "zones-line", type: "line", source: "zones",
                   paint: { "line-color": "#d7191c", "line-width": 2, "line-dasharray": [2, 1] } });
    // routes: a light casing under the line so it stands out on every zone colour
    map.addLayer({ id: "routes-casing", type: "line", source: "routes",
                   layout: { "line-join": "round", "line-cap": "round" },
                   paint: { "line-color": "#ffffff", "line-opacity": 0.95,
                            "line-width": ["case", ["get", "selected"], 11, 7] } });
    map.addLayer({ id: "routes-line", type: "line", source: "routes",
                   layout: { "line-join": "round", "line-cap": "round" },
                   paint: { "line-color": ["get", "color"], "line-width": ["case", ["get", "selected"], 6, 3.5] } });
    map.addLayer({ id: "routes-hit", type: "line", source: "routes",
                   paint: { "line-color": "#000000", "line-opacity": 0, "line-width": 18 } });
  }

  // -- routes -------------------------------------------------------------------------------------
  function drawRoutes() {
    var feats = state.routes.map(function (f, i) {
      return { type: "Feature", geometry: f.geometry,
               properties: { idx: i, color: ROUTE_COLORS[i % ROUTE_COLORS.length], selected: i === state.selected,
                             name: f.properties.name || "route " + (i + 1),
                             length_m: f.properties.length_m } };
    });
    // the selected route last, so it is drawn on top
    feats.sort(function (a, b) { return (a.properties.selected ? 1 : 0) - (b.properties.selected ? 1 : 0); });
    var src = map.getSource("routes");
    if (src) { src.setData({ type: "FeatureCollection", features: feats }); }
    var list = $("route-list");
    clear(list);
    state.routes.forEach(function (f, i) {
      var li = el("li", { "class": i === state.selected ? "route-item selected" : "route-item",
                          "data-i": String(i), tabindex: "0", role: "button",
                          "aria-pressed": i === state.selected ? "true" : "false" });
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
    showMetrics();
  }
  function selectRoute(i) {
    state.selected = i;
    drawRoutes();
    document.body.dataset.selected = String(i);
  }
  var METRICS = [
    ["length_m", "length", 1, "m"], ["peak_risk", "peak risk", 3, ""],
    ["cumulative_risk", "cumulative risk", 2, "risk·m"], ["min_clearance_m", "clearance", 1, "m"],
    ["flight_time_s", "flight time", 0, "s"], ["planning_time_s", "planning time", 3, "s"],
    ["waypoints", "waypoints", 0, ""]
  ];
  function showMetrics() {
    var body = $("metrics").tBodies[0];
    clear(body);
    var f = state.routes[state.selected];
    $("downloads").hidden = !f;
    if (!f) { return; }
    var p = f.properties;
    if (p.touches_obstacle) {
      setStatus("this route failed the safety check against the map's buildings and no-fly zones" +
                (p.safety ? " (" + p.safety + ")" : "") + ": it is not safe to fly, and no file is offered",
                "error");
    }
    $("downloads").hidden = !SERVICE && !Object.keys(f.exports || {}).length;
    var name = el("tr");
    name.appendChild(el("td", null, "route"));
    name.appendChild(el("td", { "data-key": "name" }, p.name || "route " + (state.selected + 1)));
    body.appendChild(name);
    METRICS.forEach(function (m) {
      if (!(m[0] in p)) { return; }
      var tr = el("tr");
      tr.appendChild(el("td", null, m[1]));
      var v = p[m[0]];
      tr.appendChild(el("td", { "data-key": m[0] }, typeof v === "number" ? fmt(v, m[2], m[3]) : v));
      body.appendChild(tr);
    });
  }

  // -- planning (service mode) --------------------------------------------------------------------
  function marker(kind, lngLat) {
    var node = el("div", { "class": "marker marker-" + kind, role: "img", "aria-label": kind, title: kind + " (drag to move)" });
    node.textContent = kind === "start" ? "A" : "B";
    var mk = new maplibregl.Marker({ element: node, draggable: true }).setLngLat(lngLat).addTo(map);
    mk.on("dragend", function () {
      var p = mk.getLngLat();
      state[kind] = [p.lng, p.lat];
      plan();
    });
    return mk;
  }
  function setPoint(kind, lngLat) {
    state[kind] = lngLat;
    var key = kind + "Marker";
    if (state[key]) { state[key].setLngLat(lngLat); } else { state[key] = marker(kind, lngLat); }
  }
  function numberInput(id) {
    var v = parseFloat($(id).value);
    return isFinite(v) && v >= 0 ? v : null;
  }
  function routeBody() {
    var body = { from: state.start, to: state.goal };
    var snap = numberInput("snap"), w = numberInput("risk-weight");
    if (snap !== null && snap > 0) { body.snap_m = snap; }
    if (w !== null) { body.risk_weight = w; }
    return body;
  }
  function plan() {
    if (!state.start || !state.goal) { return; }
    var ticket = ++state.planning;
    setStatus("planning…", "busy");
    document.body.dataset.planning = "1";
    fetch(apiUrl("/routes"), { method: "POST", headers: headers(), body: JSON.stringify(routeBody()) })
      .then(function (resp) {
        return resp.json().then(function (body) { return { resp: resp, body: body }; });
      })
      .then(function (r) {
        if (ticket !== state.planning) { return; } // a newer request is on its way
        document.body.dataset.planning = "0";
        if (!r.resp.ok) {
          state.routes = []; state.selected = -1; drawRoutes();
          setStatus(problemText(r.resp, r.body), "error");
          document.body.dataset.routeStatus = String(r.resp.status);
          return;
        }
        r.body.properties.name = "route";
        if (r.body.properties.airspace_version !== state.airspace) { loadZones(); }
        state.routes = [r.body];
        state.selected = 0;
        drawRoutes();
        var zones = r.body.properties.zones_applied || [];
        setStatus("route planned and verified against the buildings" +
                  (zones.length ? " and " + zones.length + " live no-fly zone(s)" : ""), "ok");
        document.body.dataset.routeStatus = "200";
      })
      .catch(function (err) {
        if (ticket !== state.planning) { return; }
        document.body.dataset.planning = "0";
        setStatus("the service cannot be reached: " + err.message, "error");
      });
  }
  function clearRoute() {
    ["startMarker", "goalMarker"].forEach(function (k) { if (state[k]) { state[k].remove(); state[k] = null; } });
    state.start = state.goal = null;
    state.routes = []; state.selected = -1;
    drawRoutes();
    setStatus("");
  }

  // -- downloads ------------------------------------------------------------------------------------
  var MEDIA = { geojson: "application/geo+json", plan: "application/json",
                kml: "application/vnd.google-earth.kml+xml", gpx: "application/gpx+xml" };
  function saveText(text, format) {
    var blob = new Blob([text], { type: MEDIA[format] });
    var a = el("a", { href: URL.createObjectURL(blob), download: "skyroute-route." + format });
    document.body.appendChild(a);
    a.click();
    setTimeout(function () { URL.revokeObjectURL(a.href); a.remove(); }, 0);
  }
  function download(format) {
    var f = state.routes[state.selected];
    if (!f) { return; }
    if (!SERVICE) {
      var text = (f.exports || {})[format];
      if (!text && format === "geojson") {
        text = JSON.stringify({ type: "Feature", properties: f.properties, geometry: f.geometry });
      }
      if (text) { saveText(text, format); } else { setStatus("this file holds no " + format + " export", "error"); }
      return;
    }
    if (format === "geojson") {
      saveText(JSON.stringify({ type: "Feature", properties: f.properties, geometry: f.geometry }, null, 1), format);
      return;
    }
    fetch(apiUrl("/routes?format=" + format), { method: "POST", headers: headers(), body: JSON.stringify(routeBody()) })
      .then(function (resp) {
        if (!resp.ok) { return resp.json().then(function (b) { throw new Error(problemText(resp, b)); }); }
        return resp.text();
      })
      .then(function (text) { saveText(text, format); })
      .catch(function (err) { setStatus(err.message, "error"); });
  }

  // -- panel: layers, legend, collapse --------------------------------------------------------------
  var LAYER_GROUPS = {
    cells: ["cells-fill"], buildings: ["buildings-fill", "buildings-line", "buildings-blocking"],
    routes: ["routes-casing", "routes-line", "routes-hit"]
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
      info.zones.forEach(function (z) {
        box.appendChild(legendRow(z.color, z.label + " · " + z.count.toLocaleString("en") + " cells"));
      });
    }
    if (info.cells_note) { box.appendChild(el("p", { "class": "note" }, info.cells_note)); }
    if (SERVICE) {
      box.appendChild(el("h3", null, "Live no-fly zones"));
      box.appendChild(legendRow("#d7191c", "zone added to the service (routes avoid it)"));
    }
    box.appendChild(el("h3", null, "Route"));
    box.appendChild(legendRow(ROUTE_COLORS[0], "route (white casing); A start, B goal"));
  }
  function setPanel(open) {
    document.body.classList.toggle("panel-closed", !open);
    $("panel-toggle").setAttribute("aria-expanded", open ? "true" : "false");
    setTimeout(function () { map.resize(); }, 0);
  }

  // -- tooltips -------------------------------------------------------------------------------------
  var tip = $("tooltip");
  function tooltipLines(f) {
    var p = f.properties;
    if (f.layer.id === "routes-hit") {
      return [String(p.name || "route"), "length " + fmt(p.length_m, 1, "m"), "click to select"];
    }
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
  function onMove(e) {
    if (GEO) { $("coords").textContent = "lon " + e.lngLat.lng.toFixed(6) + ", lat " + e.lngLat.lat.toFixed(6); }
    var ids = ["routes-hit", "zones-fill", "buildings-fill", "cells-fill"].filter(function (id) {
      return map.getLayer(id);
    });
    var feats = map.queryRenderedFeatures(e.point, { layers: ids });
    map.getCanvas().style.cursor = feats.length && feats[0].layer.id === "routes-hit" ? "pointer" : "";
    var lines = feats.length ? tooltipLines(feats[0]) : null;
    if (!lines) { tip.hidden = true; return; }
    clear(tip);
    lines.forEach(function (t, i) { tip.appendChild(el(i === 0 ? "strong" : "div", null, t)); });
    tip.style.left = (e.originalEvent.clientX + 14) + "px";
    tip.style.top = (e.originalEvent.clientY + 14) + "px";
    tip.hidden = false;
  }

  // -- events ---------------------------------------------------------------------------------------
  function onClick(e) {
    var hits = map.getLayer("routes-hit") ? map.queryRenderedFeatures(e.point, { layers: ["routes-hit"] }) : [];
    if (hits.length) { selectRoute(hits[0].properties.idx); return; }
    if (!SERVICE) { return; }
    var p = [e.lngLat.lng, e.lngLat.lat];
    if (!state.start) { setPoint("start", p); setStatus("now click the goal"); return; }
    setPoint("goal", p);
    plan();
  }
  function onKey(ev) {
    // keyboard planning: s / g set the start / goal at the map centre
    if (!SERVICE || ev.target.tagName === "INPUT") { return; }
    var c = map.getCenter();
    if (ev.key === "s") { setPoint("start", [c.lng, c.lat]); plan(); }
    if (ev.key === "g") { setPoint("goal", [c.lng, c.lat]); plan(); }
  }

  function init() {
    var facts = [];
    if (info.altitude_m) { facts.push("flight altitude " + fmt(info.altitude_m, 0, "m")); }
    if (HAS_CELLS) { facts.push(info.leaves.count.toLocaleString("en") + " cells"); }
    facts.push(info.buildings.toLocaleString("en") + " buildings");
    if (!GEO) { facts.push("local metres (no geographic reference)"); }
    $("subtitle").textContent = facts.join(" · ");
    if (SERVICE && cfg.apiKeyRequired) { $("api-key-row").hidden = false; }
    $("hint").textContent = SERVICE
      ? "Click the map to set the start (A), click again for the goal (B); drag the markers to move them. " +
        "Keys: arrows pan, + / − zoom, s / g put the start / goal at the map centre."
      : "Click a route (on the map or in the list) to see its figures. Keys: arrows pan, + / − zoom. " +
        "Planning new routes needs the service: skyroute serve.";
    $("route-options").hidden = !SERVICE;
    buildToggles();
    buildLegend();
    $("panel-toggle").addEventListener("click", function () {
      setPanel(document.body.classList.contains("panel-closed"));
    });
    if (phone()) { setPanel(false); }
    $("clear").addEventListener("click", clearRoute);
    Array.prototype.forEach.call(document.querySelectorAll("#downloads button"), function (b) {
      b.addEventListener("click", function () { download(b.getAttribute("data-format")); });
    });
    map.on("click", onClick);
    map.on("mousemove", onMove);
    map.on("mouseout", function () { tip.hidden = true; });
    map.getContainer().addEventListener("keydown", onKey);
  }

  // live no-fly zones (service only): drawn at load and whenever a route was planned on a newer airspace
  function loadZones() {
    if (!SERVICE) { return Promise.resolve(); }
    return getJson("/zones").then(function (fc) {
      state.airspace = fc.version;
      var src = map.getSource("zones");
      if (src) { src.setData(fc); }
      document.body.dataset.zones = String(fc.features.length);
    }).catch(function () { document.body.dataset.zones = "none"; }); // a saved build takes no zones
  }

  function loadData() {
    if (!SERVICE) {
      var l = cfg.layers[info.id];
      return Promise.resolve([l.buildings, l.cells ? cellsFromCompact(l.cells) : null]);
    }
    return Promise.all([getJson("/buildings"), getJson("/cells?format=compact").then(cellsFromCompact)]);
  }

  init();
  map.on("load", function () {
    map.setMinZoom(Math.max(0, map.getZoom() - 2));
    loadData().then(function (data) {
      addLayers(data[0], data[1]);
      if (!SERVICE) {
        state.routes = cfg.routes || [];
        state.selected = state.routes.length ? 0 : -1;
      }
      drawRoutes();
      return loadZones();
    }).then(function () {
      map.once("idle", function () { document.body.dataset.ready = "1"; });
    }).catch(function (err) {
      setStatus("could not load the map layers: " + err.message, "error");
      document.body.dataset.ready = "error";
    });
  });
})();
