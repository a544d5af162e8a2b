/* skyroute web planner, part: the altitude of a plan (the map's altitude or flight levels, issue 24)
 * and the altitude profile under the map (altitude against distance along the route, with the
 * buildings the route passes over).
 *
 * Registers on window.skyrouteParts; planner.js starts it (see the hooks listed there).
 * Test hooks (docs/web.md): body[data-profile] (points of the drawn profile, 0 for none),
 * window.skyroute.state.profile ({distance_m, altitude_m, buildings: [{from_m, to_m, height_m,
 * blocking}]}), window.skyroute.state.levels (the levels chosen, [] at the map's altitude).
 */
(window.skyrouteParts = window.skyrouteParts || []).push(function (sky) {
  "use strict";

  var $ = sky.$, el = sky.el, fmt = sky.fmt;
  var LEVELS = sky.config.levels || [];
  var DEFAULT_ON = [30, 60, 90];
  var SVG = "http://www.w3.org/2000/svg";
  var buildings = [];
  var shown = null; // the route the profile draws
  var hidden = false; // the user closed the profile

  function levelsOn() { return $("altitude-choice").value === "levels"; }
  function chosen() {
    return LEVELS.filter(function (l) { var c = $("level-" + l); return c && c.checked; });
  }
  function altitudeText() {
    var lv = chosen();
    if (levelsOn()) { return lv.length ? lv.map(function (l) { return fmt(l, 0, ""); }).join(" / ") + " m" : "no level chosen"; }
    return sky.info.altitude_m ? fmt(sky.info.altitude_m, 0, "m") : "–";
  }
  function sync() {
    $("level-choices").hidden = !levelsOn();
    $("altitude").textContent = altitudeText();
    sky.state.levels = levelsOn() ? chosen() : [];
  }

  // -- the profile ------------------------------------------------------------------------------------
  function bbox(ring) {
    var b = [Infinity, Infinity, -Infinity, -Infinity];
    ring.forEach(function (p) {
      b[0] = Math.min(b[0], p[0]); b[1] = Math.min(b[1], p[1]); b[2] = Math.max(b[2], p[0]); b[3] = Math.max(b[3], p[1]);
    });
    return b;
  }
  function inRing(p, ring) {
    var inside = false;
    for (var i = 0, j = ring.length - 1; i < ring.length; j = i++) {
      var a = ring[i], b = ring[j];
      if ((a[1] > p[1]) !== (b[1] > p[1]) && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]) { inside = !inside; }
    }
    return inside;
  }
  function indexBuildings(fc) {
    buildings = [];
    ((fc && fc.features) || []).forEach(function (f) {
      var g = f.geometry, polys = g && g.type === "Polygon" ? [g.coordinates] : g && g.type === "MultiPolygon" ? g.coordinates : [];
      polys.forEach(function (rings) {
        buildings.push({ rings: rings, box: bbox(rings[0]), height: f.properties.height_m, blocking: Boolean(f.properties.blocking) });
      });
    });
  }
  function buildingAt(p) {
    // the tallest building whose footprint holds p (unknown heights count as the tallest)
    var best = null;
    buildings.forEach(function (b) {
      if (p[0] < b.box[0] || p[0] > b.box[2] || p[1] < b.box[1] || p[1] > b.box[3]) { return; }
      if (!inRing(p, b.rings[0])) { return; }
      for (var k = 1; k < b.rings.length; k++) { if (inRing(p, b.rings[k])) { return; } }
      var h = typeof b.height === "number" ? b.height : Infinity;
      if (!best || h > best.h) { best = { h: h, blocking: b.blocking }; }
    });
    return best;
  }
  function profileOf(route) {
    // (distance along the route [m], altitude above ground [m]) of each waypoint, and the buildings under it
    var c = route.geometry.coordinates, p = route.properties, d = [0];
    for (var i = 1; i < c.length; i++) { d.push(d[i - 1] + sky.metresBetween(c[i - 1], c[i])); }
    var dist, alt;
    if (Array.isArray(p.altitudes_m) && p.altitudes_m.length === c.length) {
      dist = d.slice(); alt = p.altitudes_m.slice();
    } else {
      var a = typeof p.altitude_m === "number" ? p.altitude_m : sky.info.altitude_m || 0;
      dist = [0].concat(d, [d[d.length - 1]]);
      alt = [0].concat(c.map(function () { return a; }), [0]); // take-off and landing, as the flight is timed
    }
    var total = d[d.length - 1], step = Math.max(1, total / 600), runs = [], cur = null;
    for (var s = 0, seg = 0; s <= total + 1e-9; s += step) {
      while (seg < d.length - 2 && d[seg + 1] < s) { seg++; }
      var t = d[seg + 1] > d[seg] ? (s - d[seg]) / (d[seg + 1] - d[seg]) : 0;
      var q = [c[seg][0] + (c[seg + 1][0] - c[seg][0]) * t, c[seg][1] + (c[seg + 1][1] - c[seg][1]) * t];
      var b = buildingAt(q);
      if (cur && b && cur.height_m === (isFinite(b.h) ? b.h : null) && cur.to_m >= s - step * 1.01) {
        cur.to_m = s;
      } else if (b) {
        cur = { from_m: Math.max(0, s - step / 2), to_m: s, height_m: isFinite(b.h) ? b.h : null, blocking: b.blocking };
        runs.push(cur);
      } else { cur = null; }
    }
    return { distance_m: dist, altitude_m: alt, buildings: runs, length_m: total };
  }
  function niceStep(span) {
    var raw = span / 4, mag = Math.pow(10, Math.floor(Math.log10(raw))), r = raw / mag;
    return (r < 1.5 ? 1 : r < 3.5 ? 2 : r < 7.5 ? 5 : 10) * mag;
  }
  function svg(tag, attrs) {
    var e = document.createElementNS(SVG, tag);
    Object.keys(attrs || {}).forEach(function (k) { e.setAttribute(k, attrs[k]); });
    return e;
  }
  function drawProfile() {
    var box = $("profile"), chart = $("profile-chart");
    sky.clear(chart);
    if (!shown || hidden) {
      box.hidden = true;
      document.body.dataset.profile = "0";
      sky.state.profile = shown ? profileOf(shown) : null;
      return;
    }
    var pr = profileOf(shown);
    sky.state.profile = pr;
    box.hidden = false;
    // on a phone the profile sits just above the collapsed panel, whatever its header holds
    box.style.bottom = sky.phone() ? $("panel").offsetHeight + "px" : "";
    var W = Math.max(200, chart.clientWidth || 600), H = sky.phone() ? 86 : 110, L = 34, R = 8, T = 8, B = 18;
    var known = pr.buildings.map(function (b) { return b.height_m || 0; });
    var top = Math.max.apply(null, pr.altitude_m.concat(known, [10])) * 1.15;
    var len = Math.max(pr.length_m, 1);
    function X(m) { return L + (W - L - R) * m / len; }
    function Y(m) { return T + (H - T - B) * (1 - Math.min(m, top) / top); }
    var root = svg("svg", { width: W, height: H, viewBox: "0 0 " + W + " " + H, role: "img",
                            "aria-label": "altitude against distance: " + fmt(pr.length_m, 0, "m") + " long, highest " +
                                          fmt(Math.max.apply(null, pr.altitude_m), 0, "m") });
    var yStep = niceStep(top);
    for (var y = 0; y <= top; y += yStep) {
      root.appendChild(svg("line", { x1: L, x2: W - R, y1: Y(y), y2: Y(y), stroke: "#ddd" }));
      var lab = svg("text", { x: L - 4, y: Y(y) + 4, "text-anchor": "end", "font-size": 10, fill: "#555" });
      lab.textContent = fmt(y, 0, "");
      root.appendChild(lab);
    }
    pr.buildings.forEach(function (b) {
      var h = b.height_m === null ? top : b.height_m;
      var r = svg("rect", { x: X(b.from_m), y: Y(h), width: Math.max(1, X(b.to_m) - X(b.from_m)), height: Y(0) - Y(h),
                            fill: b.height_m === null ? "#bdbdbd" : b.blocking ? "#616161" : "#9e9e9e",
                            "class": "profile-building" });
      var t = svg("title");
      t.textContent = b.height_m === null ? "building of unknown height (an obstacle)" : "building " + fmt(b.height_m, 1, "m");
      r.appendChild(t);
      root.appendChild(r);
    });
    var pts = pr.distance_m.map(function (m, i) { return X(m).toFixed(1) + "," + Y(pr.altitude_m[i]).toFixed(1); });
    root.appendChild(svg("polyline", { points: pts.join(" "), fill: "none", stroke: "#0072B2", "stroke-width": 2.5,
                                       "class": "profile-route" }));
    [["0 m", L, "start"], [fmt(pr.length_m, 0, "m"), W - R, "end"]].forEach(function (a) {
      var t = svg("text", { x: a[1], y: H - 4, "text-anchor": a[2], "font-size": 10, fill: "#555" });
      t.textContent = a[0];
      root.appendChild(t);
    });
    var unit = svg("text", { x: 2, y: T + 8, "font-size": 10, fill: "#555" });
    unit.textContent = "m";
    root.appendChild(unit);
    chart.appendChild(root);
    document.body.dataset.profile = String(pr.distance_m.length);
  }

  return {
    init: function () {
      if (!sky.service) { $("levels-box").hidden = true; }
      var box = $("level-choices");
      LEVELS.forEach(function (l) {
        var input = el("input", { type: "checkbox", id: "level-" + l, value: String(l) });
        input.checked = DEFAULT_ON.indexOf(l) >= 0;
        input.addEventListener("change", function () { sync(); sky.plan(); });
        var label = el("label", { "for": "level-" + l, "class": "level" });
        label.appendChild(input);
        label.appendChild(document.createTextNode(" " + fmt(l, 0, "m")));
        box.appendChild(label);
      });
      if (!LEVELS.length) { $("levels-box").hidden = true; }
      $("altitude-choice").addEventListener("change", function () { sync(); sky.plan(); });
      $("profile-hide").addEventListener("click", function () { hidden = true; drawProfile(); });
      window.addEventListener("resize", drawProfile);
      if (window.ResizeObserver) { // the collapsed panel grows with its status: the profile stays above it
        new ResizeObserver(function () {
          if (!$("profile").hidden) { $("profile").style.bottom = sky.phone() ? $("panel").offsetHeight + "px" : ""; }
        }).observe($("panel"));
      }
      sync();
    },
    loaded: function (data) { indexBuildings(data.buildings); drawProfile(); },
    request: function (body, asked) {
      sync();
      if (!levelsOn()) { return null; }
      var lv = chosen();
      if (!lv.length) { return "choose at least one flight level, or fly at the map's altitude"; }
      if (asked.vias.length) {
        return "via points are not planned over flight levels yet: remove the vias, or fly at the map's altitude";
      }
      body.levels = lv;
      delete body.snap_m; // a 3D route takes off at A and lands at B as placed
      delete body.suboptimality;
      return null;
    },
    route: function (route) { shown = route; if (route) { hidden = false; } drawProfile(); },
    metrics: function (p, row) {
      if (Array.isArray(p.flight_levels_m)) {
        var used = (p.altitudes_m || []).filter(function (a) { return a > 0; });
        row("levels", "flight_levels_m", p.flight_levels_m.map(function (l) { return fmt(l, 0, ""); }).join(" / ") + " m");
        row("highest", "max_altitude_m", fmt(used.length ? Math.max.apply(null, used) : 0, 0, "m"));
      }
      if (typeof p.climb_m === "number") { row("climb", "climb_m", fmt(p.climb_m, 0, "m")); }
      if (typeof p.descent_m === "number") { row("descent", "descent_m", fmt(p.descent_m, 0, "m")); }
    },
    problem: function (err) {
      if (!levelsOn() || !err.body || !err.body.detail) { return null; }
      var d = String(err.body.detail);
      if (d.indexOf("live zones") >= 0) {
        return "flight levels do not plan around no-fly zones yet, and this map has some: fly at the map's altitude, or delete the zones";
      }
      return null;
    }
  };
});
