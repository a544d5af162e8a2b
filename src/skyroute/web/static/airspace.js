/* skyroute web planner, part: shared airspace (issues 25, 26). Others' ASTM F3548 operational
 * intents (the service's stored ones, GET /v1/maps/{id}/intents, and a file the user loads) are
 * drawn on the map under a time slider; the planned route's own 4D volumes
 * (properties.volumes) are drawn with them; with "plan around them" the route request carries
 * the intents, the departure and the wait allowed, and the service deconflicts the route.
 *
 * Registers on window.skyrouteParts; planner.js starts it (see the hooks listed there).
 * Test hooks (docs/web.md): body[data-intents] (intents drawn; "none" when the service keeps
 * none), body[data-time] (the slider's time, ms since the epoch), window.skyroute.state.intents
 * ({stored, file, fileName}) and window.skyroute.state.timeView ({time_ms, intents: ids active
 * then, volumes: legs of the route active then}).
 */
(window.skyrouteParts = window.skyrouteParts || []).push(function (sky) {
  "use strict";

  var $ = sky.$, el = sky.el, fmt = sky.fmt, map = sky.map;
  var HORIZON_MS = 6 * 3600 * 1000; // the stored intents read: now .. now + 6 h (the endpoint's default)
  var INTENT_COLOR = "#e65100", VOLUME_COLOR = "#6a1b9a";
  var state = sky.state;
  state.intents = { stored: [], file: [], fileName: null };
  state.timeView = { time_ms: Date.now(), intents: [], volumes: [] };
  var storeAvailable = sky.service && sky.config.storedIntents === true;
  var follow = true; // the slider follows the clock until the user moves it
  var storedKey = "";

  function ms(t) { var v = Date.parse(t && t.value !== undefined ? t.value : t); return isFinite(v) ? v : NaN; }
  function clock(t) {
    var d = new Date(t);
    return isFinite(d) ? d.toISOString().slice(0, 16).replace("T", " ") + " UTC" : "–";
  }
  function intentId(it, i) { return String((it && it.reference && it.reference.id) || "intent " + (i + 1)); }
  function allIntents() {
    var seen = {}, out = [];
    state.intents.file.concat(state.intents.stored).forEach(function (it, i) {
      var id = intentId(it, i);
      if (!seen[id]) { seen[id] = true; out.push(it); }
    });
    return out;
  }

  // -- F3548 volumes -> GeoJSON ------------------------------------------------------------------------
  function outlineOf(v3) {
    if (v3 && v3.outline_polygon && Array.isArray(v3.outline_polygon.vertices)) {
      var ring = v3.outline_polygon.vertices.map(function (p) { return [Number(p.lng), Number(p.lat)]; });
      if (ring.length >= 3) { ring.push(ring[0]); return ring; }
      return null;
    }
    var c = v3 && v3.outline_circle;
    if (c && c.center && c.radius) {
      var r = Number(c.radius.value) * (c.radius.units === "FT" ? 0.3048 : 1);
      return r > 0 ? sky.circlePolygon([Number(c.center.lng), Number(c.center.lat)], r) : null;
    }
    return null;
  }
  function intentFeatures() {
    var feats = [];
    allIntents().forEach(function (it, i) {
      var d = it.details || {}, ref = it.reference || {}, id = intentId(it, i);
      [["volumes", false], ["off_nominal_volumes", true]].forEach(function (kind) {
        (d[kind[0]] || []).forEach(function (v4, k) {
          var ring = outlineOf(v4.volume);
          if (!ring) { return; }
          var v3 = v4.volume || {};
          feats.push({ type: "Feature", geometry: { type: "Polygon", coordinates: [ring] },
                       properties: { id: id, k: k, off_nominal: kind[1], priority: d.priority === undefined ? 0 : d.priority,
                                     state: String(ref.state || ""), t0: ms(v4.time_start), t1: ms(v4.time_end),
                                     lower: v3.altitude_lower ? Number(v3.altitude_lower.value) : null,
                                     upper: v3.altitude_upper ? Number(v3.altitude_upper.value) : null,
                                     reference: v3.altitude_lower ? String(v3.altitude_lower.reference || "") : "" } });
        });
      });
    });
    return feats;
  }
  function volumeFeatures() {
    var r = state.plan.route, vols = (r && r.properties.volumes) || [];
    return vols.map(function (v) {
      return { type: "Feature", geometry: { type: "Polygon", coordinates: [v.outline] },
               properties: { leg: v.leg, t0: ms(v.start), t1: ms(v.end), lower: v.altitude_m[0], upper: v.altitude_m[1] } };
    });
  }

  // -- the time slider -----------------------------------------------------------------------------------
  var intentFc = sky.empty, volumeFc = sky.empty;
  function activeAt(T) { return ["all", ["<=", ["get", "t0"], T], [">=", ["get", "t1"], T]]; }
  function restyle() {
    var T = state.timeView.time_ms;
    if (map.getLayer("intents-fill")) {
      map.setPaintProperty("intents-fill", "fill-opacity", ["case", activeAt(T), 0.35, 0.05]);
      map.setPaintProperty("intents-line", "line-opacity", ["case", activeAt(T), 1, 0.25]);
      map.setPaintProperty("route-volumes-fill", "fill-opacity", ["case", activeAt(T), 0.3, 0.03]);
      map.setPaintProperty("route-volumes-line", "line-opacity", ["case", activeAt(T), 0.9, 0.15]);
    }
    var on = function (f) { return f.properties.t0 <= T && T <= f.properties.t1; };
    var ids = {};
    intentFc.features.filter(on).forEach(function (f) { ids[f.properties.id] = true; });
    state.timeView.intents = Object.keys(ids).sort();
    state.timeView.volumes = volumeFc.features.filter(on).map(function (f) { return f.properties.leg; });
    document.body.dataset.time = String(Math.round(T));
    $("time-label").textContent = clock(T) + (Math.abs(T - Date.now()) < 60000 ? " (now)" : "") + " · " +
      state.timeView.intents.length + " intent(s) active" +
      (volumeFc.features.length ? ", route " + (state.timeView.volumes.length ? "flying" : "not flying") : "");
  }
  function setRange() {
    var now = Date.now(), lo = now, hi = now + 3600 * 1000;
    intentFc.features.concat(volumeFc.features).forEach(function (f) {
      if (isFinite(f.properties.t0)) { lo = Math.min(lo, f.properties.t0); }
      if (isFinite(f.properties.t1)) { hi = Math.max(hi, f.properties.t1); }
    });
    lo = Math.max(lo, now - 24 * 3600 * 1000); // at most a day back and two ahead: a slider, not a calendar
    hi = Math.min(hi, now + 48 * 3600 * 1000);
    var s = $("time-slider");
    s.min = String(Math.floor(lo / 1000) * 1000);
    s.max = String(Math.ceil(hi / 1000) * 1000);
    if (follow) { state.timeView.time_ms = now; }
    state.timeView.time_ms = Math.min(Math.max(state.timeView.time_ms, Number(s.min)), Number(s.max));
    s.value = String(state.timeView.time_ms);
    $("timebar").hidden = !intentFc.features.length; // the route's own volumes alone need no slider
    restyle();
  }
  function redraw() {
    intentFc = { type: "FeatureCollection", features: intentFeatures() };
    volumeFc = { type: "FeatureCollection", features: volumeFeatures() };
    if (map.getSource("intents")) { map.getSource("intents").setData(intentFc); }
    if (map.getSource("route-volumes")) { map.getSource("route-volumes").setData(volumeFc); }
    var n = allIntents().length;
    document.body.dataset.intents = storeAvailable || state.intents.file.length ? String(n) : "none";
    listIntents();
    setRange();
  }
  function listIntents() {
    var ul = $("intent-list");
    sky.clear(ul);
    var byId = {};
    intentFc.features.forEach(function (f) {
      var p = f.properties, e = byId[p.id] || (byId[p.id] = { id: p.id, t0: p.t0, t1: p.t1, n: 0, priority: p.priority, state: p.state });
      e.t0 = Math.min(e.t0, p.t0); e.t1 = Math.max(e.t1, p.t1); e.n++;
    });
    Object.keys(byId).sort().forEach(function (id) {
      var e = byId[id];
      var li = el("li", { "data-intent": id });
      li.appendChild(el("span", null, id + " · " + clock(e.t0).slice(11) + "–" + clock(e.t1).slice(11) +
                                       " · priority " + e.priority + (e.state ? " · " + e.state : "")));
      var b = el("button", { type: "button", "class": "show-intent", "aria-label": "show " + id + " on the time slider" }, "when");
      b.addEventListener("click", function () { follow = false; state.timeView.time_ms = (e.t0 + e.t1) / 2; setRange(); });
      li.appendChild(b);
      ul.appendChild(li);
    });
    var s = state.intents;
    $("intent-summary").textContent = (storeAvailable ? s.stored.length + " stored by the service" : "the service keeps none") +
      (s.fileName ? " · " + s.file.length + " from " + s.fileName : "") +
      " · drawn at the slider's time (orange: others, purple: this route's volumes)";
    $("intent-forget").hidden = !s.fileName;
  }

  function loadStored() {
    if (!storeAvailable) { return Promise.resolve(); }
    var t0 = new Date(Date.now() - 60 * 1000).toISOString(), t1 = new Date(Date.now() + HORIZON_MS).toISOString();
    return sky.call("GET", "/intents?time_start=" + encodeURIComponent(t0) + "&time_end=" + encodeURIComponent(t1))
      .then(function (list) {
        var key = JSON.stringify(list);
        if (key === storedKey) { return; }
        storedKey = key;
        state.intents.stored = Array.isArray(list) ? list : [];
        redraw();
      }).catch(function (err) {
        if (err.status === 401 || err.status === 403 || err.status === 404) { storeAvailable = false; redraw(); }
      });
  }
  function loadFile(file) {
    file.text().then(function (text) {
      var doc;
      try { doc = JSON.parse(text); } catch (e) { doc = null; }
      if (doc && !Array.isArray(doc) && Array.isArray(doc.operational_intents)) { doc = doc.operational_intents; }
      if (!Array.isArray(doc)) {
        sky.setStatus(file.name + " is not an intents file: a JSON array of F3548 OperationalIntent objects (reference + details) is expected", "error");
        return;
      }
      state.intents.file = doc;
      state.intents.fileName = file.name;
      redraw();
      sky.setStatus(doc.length + " intent(s) loaded from " + file.name, "ok");
      sky.plan();
    });
  }
  function departIso() {
    var v = $("depart").value;
    if (!v) { return null; }
    var d = new Date(v);
    return isFinite(d) ? d.toISOString() : "bad";
  }

  return {
    init: function () {
      $("intents-section").hidden = !sky.service;
      sky.layerGroups.intents = ["intents-fill", "intents-line", "route-volumes-fill", "route-volumes-line"];
      $("intent-file").addEventListener("change", function () {
        if (this.files && this.files[0]) { loadFile(this.files[0]); this.value = ""; }
      });
      $("intent-forget").addEventListener("click", function () {
        state.intents.file = []; state.intents.fileName = null; redraw(); sky.plan();
      });
      $("time-slider").addEventListener("input", function () {
        follow = false;
        state.timeView.time_ms = Number(this.value);
        restyle();
      });
      ["avoid-intents", "depart", "depart-within"].forEach(function (id) { $(id).addEventListener("change", function () { sky.plan(); }); });
      $("depart-within").addEventListener("keydown", function (ev) { if (ev.key === "Enter") { ev.preventDefault(); sky.plan(); } });
    },
    layers: function () {
      map.addSource("intents", { type: "geojson", data: sky.empty });
      map.addSource("route-volumes", { type: "geojson", data: sky.empty });
      map.addLayer({ id: "intents-fill", type: "fill", source: "intents", paint: { "fill-color": INTENT_COLOR, "fill-opacity": 0.05 } }, "routes-casing");
      map.addLayer({ id: "intents-line", type: "line", source: "intents",
                     paint: { "line-color": INTENT_COLOR, "line-width": ["case", ["get", "off_nominal"], 1, 2] } }, "routes-casing");
      map.addLayer({ id: "route-volumes-fill", type: "fill", source: "route-volumes",
                     paint: { "fill-color": VOLUME_COLOR, "fill-opacity": 0.03 } }, "routes-casing");
      map.addLayer({ id: "route-volumes-line", type: "line", source: "route-volumes",
                     paint: { "line-color": VOLUME_COLOR, "line-width": 1, "line-dasharray": [2, 2] } }, "routes-casing");
      if (sky.service) {
        var box = $("legend");
        box.appendChild(el("h3", null, "Others' flights (time slider)"));
        box.appendChild(sky.legendRow(INTENT_COLOR, "another flight's intent volume (solid: active at the slider's time)"));
        box.appendChild(sky.legendRow(VOLUME_COLOR, "this route's own volumes"));
      }
      redraw();
    },
    loaded: function () { return loadStored(); },
    poll: function () { if (follow) { setRange(); } return loadStored(); },
    request: function (body, asked) {
      var dep = departIso();
      if (dep === "bad") { return "depart must be a date and time"; }
      if (dep) { body.depart = dep; }
      var wait = $("depart-within").value === "" ? 0 : parseFloat($("depart-within").value);
      if (!(isFinite(wait) && wait >= 0 && wait <= 1440)) {
        $("depart-within").setAttribute("aria-invalid", "true");
        return "may wait must be a number of minutes from 0 to 1440, got '" + $("depart-within").value + "'";
      }
      $("depart-within").setAttribute("aria-invalid", "false");
      var intents = allIntents();
      if (!$("avoid-intents").checked || !intents.length) { return null; }
      if (asked.vias.length) {
        return "via points are not planned around others' flights yet: remove the vias, or untick 'plan around them'";
      }
      if (body.levels) {
        return "flight levels are not planned around others' flights yet: fly at the map's altitude, or untick 'plan around them'";
      }
      body.intents = intents;
      if (wait > 0) { body.depart_within_s = wait * 60; }
      return null;
    },
    route: function () { follow = follow || !state.plan.route; redraw(); },
    said: function (route) {
      var d = route.properties.deconfliction;
      if (!d || !d.intents) { return null; }
      var parts = [];
      if (d.avoided && d.avoided.length) { parts.push("flies around " + d.avoided.join(", ")); }
      if (d.delay_s > 0) { parts.push("leaves " + fmt(d.delay_s / 60, 1, "min") + " later"); }
      return "Clear of " + d.intents + " other flight(s)" + (parts.length ? ": " + parts.join(" and ") : "");
    },
    metrics: function (p, row) {
      if (typeof p.depart === "string") { row("departs", "depart", clock(p.depart)); }
      if (typeof p.arrive === "string") { row("arrives", "arrive", clock(p.arrive)); }
    },
    problem: function (err) {
      var b = err.body || {};
      if (b.code !== "intent-conflict") { return null; }
      var c = (b.conflicts || []).map(function (x) {
        return x.intent_id + " (" + clock(x.start).slice(11) + "–" + clock(x.end).slice(11) + ")";
      });
      var wait = parseFloat($("depart-within").value) || 0;
      return "other flights block every way" + (wait > 0 ? " within the " + fmt(wait, 0, "min") + " wait allowed" : "") +
        (c.length ? ": " + c.join(", ") : "") + ". Allow a longer wait, depart later, or move A or B";
    }
  };
});
