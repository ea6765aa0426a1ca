// The report's charts (dlcc_pin.report.charts): each figure's panels drawn with uPlot from the
// JSON block #dlcc-charts. A drag zooms (time panels: the figure's panels together), a double
// click goes back, the values under the cursor are read out below each panel.
(function () {
  "use strict";
  const block = document.getElementById("dlcc-charts");
  if (!block || typeof uPlot === "undefined") return;
  const FONT = "11px system-ui, sans-serif";

  function floats(text) {
    const bytes = atob(text), raw = new Uint8Array(bytes.length);
    for (let i = 0; i < bytes.length; i++) raw[i] = bytes.charCodeAt(i);
    return Array.from(new Float32Array(raw.buffer), v => (Number.isNaN(v) ? null : v));
  }

  function fmt(v) {
    if (v == null) return "-";
    const a = Math.abs(v);
    return a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(3) : v.toPrecision(4);
  }

  function stroke(l) {
    return {stroke: l.color, width: l.width, dash: l.dash || undefined, points: {show: false},
            label: l.label};
  }

  // Horizontal and vertical lines, then the marked points, drawn on the plot area after the
  // series (a time panel's mark is at an index of its x, an x-y panel's at an x value).
  function overlay(p) {
    return u => {
      const ctx = u.ctx, b = u.bbox, r = devicePixelRatio;
      ctx.save();
      ctx.beginPath();
      ctx.rect(b.left, b.top, b.width, b.height);
      ctx.clip();
      const line = (l, horizontal) => {
        const pos = Math.round(u.valToPos(l.at, horizontal ? "y" : "x", true)) + 0.5;
        ctx.beginPath();
        ctx.strokeStyle = l.color;
        ctx.lineWidth = (l.width || 1) * r;
        ctx.setLineDash((l.dash || []).map(d => d * r));
        if (horizontal) { ctx.moveTo(b.left, pos); ctx.lineTo(b.left + b.width, pos); }
        else { ctx.moveTo(pos, b.top); ctx.lineTo(pos, b.top + b.height); }
        ctx.stroke();
      };
      p.hlines.forEach(l => line(l, true));
      p.vlines.forEach(l => line(l, false));
      ctx.setLineDash([]);
      p.marks.forEach(m => {
        const x = u.mode === 1 ? u.data[0][m.at] : m.at;
        ctx.beginPath();
        ctx.arc(u.valToPos(x, "x", true), u.valToPos(m.y, "y", true), m.size / 2 * r, 0, 2 * Math.PI);
        if (m.hollow) { ctx.strokeStyle = m.color; ctx.lineWidth = 1.8 * r; ctx.stroke(); }
        else { ctx.fillStyle = m.color; ctx.fill(); }
      });
      ctx.restore();
    };
  }

  // Tick labels with as many decimals as the tick spacing has.
  function ticks(u, splits) {
    const step = splits.length > 1 ? Math.abs(splits[1] - splits[0]) : 1;
    const big = Math.max(...splits.map(Math.abs));
    if (step > 0 && (step < 1e-4 || big >= 1e6)) return splits.map(v => v.toExponential(1));
    let digits = 0;
    while (digits < 8 && Math.abs(step * 10 ** digits - Math.round(step * 10 ** digits)) > 1e-6)
      digits++;
    return splits.map(v => v.toFixed(digits));
  }

  // True scale: one unit per pixel on both axes, the data box centred.
  function equalRange(p, key) {
    return u => {
      const [x0, x1] = p.xlim, [y0, y1] = p.ylim;
      const w = Math.max(u.bbox.width, 1), h = Math.max(u.bbox.height, 1);
      const unit = Math.max((x1 - x0) / w, (y1 - y0) / h);
      const c = key === "x" ? (x0 + x1) / 2 : (y0 + y1) / 2, half = unit * (key === "x" ? w : h) / 2;
      return [c - half, c + half];
    };
  }

  // A time panel's y range: the figure's view at full extent (always, when fixed); zoomed,
  // the data in view.
  function yRange(p, full) {
    return (u, lo, hi) => {
      if (!p.ylim) return uPlot.rangeNum(lo, hi, 0.1, true);
      if (p.fixed || lo == null || (lo <= full[0] && hi >= full[1])) return p.ylim;
      const pad = Math.max((hi - lo) * 0.08, 1e-9);
      return [lo - pad, hi + pad];
    };
  }

  function extent(arrays) {
    let lo = Infinity, hi = -Infinity;
    arrays.forEach(a => a.forEach(v => { if (v != null) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }));
    return [lo, hi];
  }

  function timePanel(p) {
    const x = floats(p.x), ys = p.lines.map(l => floats(l.y));
    const data = [x, ...ys], series = [{label: p.xlabel}, ...p.lines.map(stroke)];
    const full = extent(ys.concat(p.marks.map(m => [m.y])));
    return {data, series, scales: {x: {time: false}, y: {range: yRange(p, full)}}, mode: 1};
  }

  function xyPanel(p) {
    const data = [null], series = [{}];
    p.lines.forEach(l => { data.push([floats(l.x), floats(l.y)]); series.push(stroke(l)); });
    if (!p.lines.length) {  // marks only: uPlot needs one series to lay out the scales
      data.push([[p.xlim[0]], [p.ylim[0]]]);
      series.push({stroke: "rgba(0,0,0,0)", width: 0, points: {show: false}});
    }
    series.forEach((s, i) => { if (i > 0) s.facets = [{scale: "x", auto: true}, {scale: "y", auto: true}]; });
    const scales = p.equal ? {x: {time: false, range: equalRange(p, "x")}, y: {range: equalRange(p, "y")}}
      : {x: {time: false, range: () => p.xlim}, y: {range: () => p.ylim}};
    return {data, series, scales, mode: 2};
  }

  function readout(u, p, out) {
    const i = u.cursor.idx, parts = [];
    if (u.mode === 1) {
      if (i == null) { out.textContent = "\u00a0"; return; }
      parts.push(`${p.xlabel.replace(/ \(.*\)$/, "")} = ${fmt(u.data[0][i])}`);
      p.lines.forEach((l, k) => { if (l.label) parts.push(`${l.label} ${fmt(u.data[k + 1][i])}`); });
    } else {
      if (u.cursor.left == null || u.cursor.left < 0) { out.textContent = "\u00a0"; return; }
      parts.push(`${p.xlabel} = ${fmt(u.posToVal(u.cursor.left, "x"))}`,
                 `${p.ylabel} = ${fmt(u.posToVal(u.cursor.top, "y"))}`);
    }
    out.textContent = parts.join(",  ");
  }

  function draw(fig) {
    const box = document.getElementById("fig-" + fig.id);
    if (!box) return;
    const grid = box.querySelector(".panels"), plots = [];
    grid.style.gridTemplateColumns = `repeat(${fig.columns}, minmax(0, 1fr))`;
    let syncing = false;
    fig.panels.forEach((p, n) => {
      const wide = p.wide ? fig.columns : 1, cell = document.createElement("div");
      const last = n >= fig.panels.length - fig.columns || p.group !== "t";  // an x label
      cell.className = "panel";
      if (wide > 1) cell.style.gridColumn = "1 / -1";
      const title = document.createElement("div");
      title.className = "panel-title" + (p.alert ? " bad" : "");
      title.textContent = p.title || "\u00a0";
      const out = document.createElement("div");
      out.className = "readout";
      out.textContent = "\u00a0";
      cell.append(title);
      grid.append(cell);
      const spec = p.x !== undefined ? timePanel(p) : xyPanel(p);
      const opts = {
        mode: spec.mode, width: Math.max(cell.clientWidth, 200), height: p.height,
        legend: {show: false}, series: spec.series, scales: spec.scales,
        cursor: spec.mode === 1 ? {sync: {key: fig.id + (p.group || "")}, drag: {x: true, y: false}}
          : {drag: {x: true, y: true, uni: 20}, points: {show: false}},
        axes: [{label: last ? p.xlabel : "", font: FONT, labelFont: FONT, labelSize: last ? 16 : 0,
                size: 28, values: ticks},
               {label: p.ylabel, font: FONT, labelFont: FONT, labelSize: 16, values: ticks}],
        hooks: {
          draw: [overlay(p)],
          setCursor: [u => readout(u, p, out)],
          ready: p.equal ? [u => { u.setScale("x", {min: null, max: null}); u.setScale("y", {min: null, max: null}); }] : [],
          setScale: [(u, key) => {
            if (key !== "x" || syncing || spec.mode !== 1) return;
            syncing = true;
            plots.forEach(([other, group]) => {
              if (other !== u && group === p.group)
                other.setScale("x", {min: u.scales.x.min, max: u.scales.x.max});
            });
            syncing = false;
          }],
        },
      };
      const plot = new uPlot(opts, spec.data, cell);
      cell.append(out);
      plots.push([plot, p.x !== undefined ? p.group : null]);
      new ResizeObserver(() => {
        const w = Math.max(cell.clientWidth, 200);
        if (Math.abs(w - plot.width) > 1) plot.setSize({width: w, height: p.height});
      }).observe(cell);
    });
    const legend = box.querySelector(".legend");
    fig.legend.forEach(e => {
      const item = document.createElement("span"), key = document.createElement("span");
      key.className = "key" + (e.mark ? " " + e.mark : "");
      key.style.setProperty("--c", e.color);
      if (e.dash) key.style.borderTopStyle = e.dash[0] > 3 ? "dashed" : "dotted";
      item.append(key, document.createTextNode(e.label));
      legend.append(item);
    });
  }

  JSON.parse(block.textContent).forEach(draw);
})();
