// The interactive part of the geotagger report. Everything drawn comes from the JSON in
// #report-data and is written with textContent or DOM properties only, never as HTML.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("report-data").textContent);
  var map = L.map("map", {maxZoom: 24, zoomSnap: 0.25, attributionControl: false});
  var overlays = {};
  function group(name, layers, show) {
    var g = L.featureGroup(layers);
    overlays[name] = g;
    if (show) { g.addTo(map); }
    return g;
  }
  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined && text !== null) { e.textContent = String(text); }
    if (cls) { e.className = cls; }
    return e;
  }
  function fmt(v, digits) {
    return (v === null || v === undefined) ? "–" : (typeof v === "number" ? v.toFixed(digits) : String(v));
  }

  if (data.heat) {
    group("map prior W(x)", [L.imageOverlay(data.heat.src, data.heat.bounds, {opacity: 0.6})], false);
  }
  group("OSM buildings", data.buildings.map(function (p) {
    return L.polygon(p, {color: "#a0aec0", weight: 1, fillColor: "#e2e8f0", fillOpacity: 0.9, interactive: false});
  }), true);
  group("OSM roads", data.roads.map(function (l) {
    return L.polyline(l, {color: "#cbd5e0", weight: 6, interactive: false});
  }), true);
  if (data.corrections) {
    var arrows = [];
    data.corrections.forEach(function (c) {
      arrows.push(L.polyline(c.line, {color: "#dd6b20", weight: 2, interactive: false}));
      if (c.head) { arrows.push(L.polygon(c.head, {color: "#dd6b20", weight: 1, fillOpacity: 1, interactive: false})); }
    });
    group("corrections (raw → corrected)", arrows, true);
  }
  function cameras(list, name, color, fill) {
    return group(name, list.map(function (c) {
      var m = L.circleMarker(c.ll, {radius: 4, color: color, weight: 1.5, fillColor: fill, fillOpacity: 1,
                                    className: "camera-marker"});
      if (c.id !== null) { m.bindTooltip(el("span", c.id)); }
      return m;
    }), true);
  }
  if (data.raw_cameras) { cameras(data.raw_cameras, "raw cameras", "#718096", "#e2e8f0"); }
  if (data.corrected_cameras) { cameras(data.corrected_cameras, "corrected cameras", "#1a365d", "#2b6cb0"); }
  group("95 % ellipses", data.assets.filter(function (a) { return a.ellipse; }).map(function (a) {
    return L.polygon(a.ellipse, {color: "#2f855a", weight: 1, fillColor: "#38a169", fillOpacity: 0.15,
                                 interactive: false});
  }), true);
  if (data.truth) {
    group("ground truth", data.truth.map(function (t) {
      return L.circleMarker(t, {radius: 7, color: "#000", weight: 2, fill: false, className: "truth-marker"});
    }), true);
  }
  if (data.matches) {
    group("matches", data.matches.map(function (m) {
      return L.polyline(m, {color: "#000", weight: 1, dashArray: "3 3", interactive: false});
    }), true);
  }
  var rays = L.layerGroup().addTo(map);
  var panel = document.getElementById("asset-panel");
  var markers = {};
  var rowsById = {};
  document.querySelectorAll("#assets-table tbody tr").forEach(function (tr) { rowsById[tr.dataset.asset] = tr; });

  function show(a) {
    rays.clearLayers();
    a.rays.forEach(function (r) {
      L.polyline(r, {color: "#d53f8c", weight: 1.5, opacity: 0.9, className: "ray", interactive: false}).addTo(rays);
    });
    panel.replaceChildren();
    panel.appendChild(el("h2", "Asset " + a.id));
    var t = el("table");
    var rows = [["class", a["class"]], ["cameras", fmt(a.n_views, 0)], ["confidence", fmt(a.confidence, 2)],
                ["sd major / minor (m)", fmt(a.sd_major_m, 2) + " / " + fmt(a.sd_minor_m, 2)],
                ["prior shift (m)", fmt(a.shift_m, 2)], ["error (m)", fmt(a.error_m, 2)], ["rays", a.rays.length]];
    Object.keys(a.extra).forEach(function (k) { rows.push([k, fmt(a.extra[k], 2)]); });
    rows.forEach(function (r) {
      var tr = el("tr");
      tr.appendChild(el("th", r[0]));
      tr.appendChild(el("td", r[1] === null || r[1] === undefined ? "–" : r[1]));
      t.appendChild(tr);
    });
    panel.appendChild(t);
    if (!a.crops.length) { panel.appendChild(el("p", "No image evidence for this asset.", "hint")); }
    a.crops.forEach(function (c) {
      var f = el("figure");
      var img = el("img", null, "crop");
      img.src = c.src;
      img.alt = c.caption;
      f.appendChild(img);
      f.appendChild(el("figcaption", c.caption));
      panel.appendChild(f);
    });
    Object.keys(rowsById).forEach(function (k) { rowsById[k].classList.toggle("selected", k === String(a.id)); });
  }

  var assetLayers = data.assets.map(function (a) {
    var m = L.circleMarker(a.ll, {radius: 7, color: "#1c4532", weight: 1.5, fillColor: "#38a169", fillOpacity: 0.95,
                                  className: "asset-marker asset-" + a.id});
    m.bindTooltip(el("span", "asset " + a.id + (a["class"] ? " · " + a["class"] : "")));  // text, not HTML
    m.on("click", function () { show(a); });
    markers[a.id] = {marker: m, asset: a};
    return m;
  });
  var assetGroup = group("assets", assetLayers, true);
  rays.addTo(map);
  overlays["rays of the selected asset"] = rays;

  var bounds = assetLayers.length ? assetGroup.getBounds() : null;
  if (!bounds) {
    var all = L.featureGroup(Object.keys(overlays).map(function (k) { return overlays[k]; }));
    bounds = all.getBounds();
  }
  if (bounds && bounds.isValid()) { map.fitBounds(bounds.pad(0.15), {maxZoom: 20}); } else { map.setView([0, 0], 2); }
  L.control.layers(null, overlays, {collapsed: false}).addTo(map);
  L.control.scale({imperial: false}).addTo(map);
  var legend = L.control({position: "bottomleft"});
  legend.onAdd = function () {
    var d = el("div", null, "legend");
    [["asset", "asset (click it)"], ["truth", "ground truth"], ["raw", "raw camera"], ["cam", "corrected camera"],
     ["corr", "correction"], ["ray", "ray"]].forEach(function (x) {
      var line = el("div");
      line.appendChild(el("i", null, x[0]));
      line.appendChild(document.createTextNode(x[1]));
      d.appendChild(line);
    });
    return d;
  };
  legend.addTo(map);

  Object.keys(rowsById).forEach(function (k) {
    rowsById[k].addEventListener("click", function () {
      var m = markers[k];
      if (m) { map.panTo(m.asset.ll); show(m.asset); }
    });
  });
  // sortable table: a click on a header sorts by its column (numbers as numbers, blanks last)
  var table = document.getElementById("assets-table");
  table.querySelectorAll("th").forEach(function (th, col) {
    function sort() {
      var asc = !th.classList.contains("asc");
      table.querySelectorAll("th").forEach(function (h) { h.classList.remove("asc", "desc"); });
      th.classList.add(asc ? "asc" : "desc");
      var body = table.tBodies[0];
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (r1, r2) {
        var a = r1.cells[col].dataset.sort, b = r2.cells[col].dataset.sort;
        if (a === "" || b === "") { return (a === "") - (b === ""); }
        var x = parseFloat(a), y = parseFloat(b);
        var c = (isNaN(x) || isNaN(y)) ? a.localeCompare(b) : x - y;
        return asc ? c : -c;
      });
      rows.forEach(function (r) { body.appendChild(r); });
    }
    th.addEventListener("click", sort);
    th.addEventListener("keydown", function (e) { if (e.key === "Enter") { sort(); } });
  });
  window.geotaggerReport = {map: map, show: function (id) { if (markers[id]) { show(markers[id].asset); } }};
})();
