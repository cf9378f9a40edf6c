// larkit trajectory viewer: a small canvas-2D renderer, no libraries, no network.
// Reads the trajectory from the JSON script element #larkit-data and exposes
// window.larkitViewer (setFrame, play, pause, setColor, setView, drawnFrame, canvasHash)
// for tests and for the console.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("larkit-data").textContent);
  var T = data.n_frames, n = data.n_vertices, m = data.n_edges;
  var canvas = document.getElementById("view");
  var ctx = canvas.getContext("2d");
  var slider = document.getElementById("frame");
  var playBtn = document.getElementById("play");
  var colorSel = document.getElementById("color");
  var followBox = document.getElementById("follow");
  var label = document.getElementById("time-label");
  var bar = document.getElementById("colorbar");
  var barCtx = bar.getContext("2d");

  var state = {
    frame: 0, playing: false, az: -0.9, el: 0.45, zoom: 1.0,
    color: data.color.default, follow: data.follow, drawnFrame: -1, drawCount: 0,
    lastTick: 0, acc: 0, obstacles: true, drawnObstacleFaces: 0,
  };
  var obstacles = data.obstacles || [];
  slider.max = String(T - 1);
  if (data.color.force) { var fo = document.createElement("option"); fo.value = fo.textContent = "force"; colorSel.appendChild(fo); }
  colorSel.value = state.color;
  followBox.checked = state.follow;

  // Scene scale: the box that holds the robot at every frame (and a morph target).
  var span = data.span;

  function colourOf(mode, v) {
    var c = data.color[mode], t = (v - c.min) / (c.max - c.min);
    if (!(t >= 0)) t = 0; if (t > 1) t = 1;
    var table = c.lut, x = t * (table.length - 1), i = Math.floor(x), f = x - i;
    var a = table[i], b = table[Math.min(i + 1, table.length - 1)];
    return "rgb(" + Math.round(a[0] + f * (b[0] - a[0])) + "," + Math.round(a[1] + f * (b[1] - a[1])) + "," +
      Math.round(a[2] + f * (b[2] - a[2])) + ")";
  }

  function centre(k) {
    var p = data.positions[k], lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (var i = 0; i < n; i++) for (var d = 0; d < 3; d++) {
      var v = p[3 * i + d]; if (v < lo[d]) lo[d] = v; if (v > hi[d]) hi[d] = v;
    }
    return [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, Math.max((lo[2] + hi[2]) / 2, span / 3)];
  }

  // Camera: orbit (azimuth, elevation) around a target, perspective at distance 1.9 span / zoom.
  function camera(k) {
    var target = state.follow ? centre(k) : data.scene_centre;
    var ca = Math.cos(state.az), sa = Math.sin(state.az), ce = Math.cos(state.el), se = Math.sin(state.el);
    var fwd = [-ce * ca, -ce * sa, -se];           // from the eye toward the target
    var right = [-sa, ca, 0];
    var up = [right[1] * fwd[2] - right[2] * fwd[1], right[2] * fwd[0] - right[0] * fwd[2], right[0] * fwd[1] - right[1] * fwd[0]];
    var dist = 1.9 * span / state.zoom;
    var eye = [target[0] - dist * fwd[0], target[1] - dist * fwd[1], target[2] - dist * fwd[2]];
    var W = canvas.width, H = canvas.height, f = 0.5 * Math.min(W, H) / Math.tan(0.35);
    return function (x, y, z) {
      var dx = x - eye[0], dy = y - eye[1], dz = z - eye[2];
      var zc = dx * fwd[0] + dy * fwd[1] + dz * fwd[2];
      if (zc < 1e-6 * dist) zc = 1e-6 * dist;
      return [W / 2 + f * (dx * right[0] + dy * right[1] + dz * right[2]) / zc,
              H / 2 - f * (dx * up[0] + dy * up[1] + dz * up[2]) / zc, zc];
    };
  }

  function niceStep(x) {
    var e = Math.pow(10, Math.floor(Math.log10(x))), best = e;
    [1, 2, 5, 10].forEach(function (s) { if (Math.abs(s * e - x) < Math.abs(best - x)) best = s * e; });
    return best;
  }

  // Ground height: 0, or bilinear in the embedded terrain grid (clamped at its border).
  function groundZ(x, y) {
    var g = data.terrain;
    if (!g) return 0;
    var fx = (x - g.x0) / (g.x1 - g.x0) * (g.n - 1), fy = (y - g.y0) / (g.y1 - g.y0) * (g.n - 1);
    fx = Math.max(0, Math.min(g.n - 1, fx)); fy = Math.max(0, Math.min(g.n - 1, fy));
    var i = Math.min(g.n - 2, Math.floor(fx)), j = Math.min(g.n - 2, Math.floor(fy)), u = fx - i, v = fy - j, H = g.heights;
    return (1 - v) * ((1 - u) * H[j][i] + u * H[j][i + 1]) + v * ((1 - u) * H[j + 1][i] + u * H[j + 1][i + 1]);
  }

  // A straight line on the ground from (x0, y0) to (x1, y1), bent over the terrain.
  function groundLine(P, x0, y0, x1, y1) {
    var steps = data.terrain ? 32 : 1;
    for (var s = 0; s <= steps; s++) {
      var x = x0 + (x1 - x0) * s / steps, y = y0 + (y1 - y0) * s / steps, p = P(x, y, groundZ(x, y));
      if (s === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]);
    }
  }

  function draw() {
    var k = state.frame, P = camera(k), W = canvas.width, H = canvas.height, dpr = window.devicePixelRatio || 1;
    ctx.save();  // every frame starts from the same context state, so a frame always looks the same
    ctx.fillStyle = "#f7f7f4"; ctx.fillRect(0, 0, W, H);
    // Ground grid z = 0 around the target.
    var c = state.follow ? centre(k) : data.scene_centre, h = 1.2 * span, step = niceStep(span / 5);
    ctx.strokeStyle = "#cfc8b6"; ctx.lineWidth = 1 * dpr; ctx.beginPath();
    var x0 = Math.floor((c[0] - h) / step) * step, y0 = Math.floor((c[1] - h) / step) * step;
    for (var gx = x0; gx <= c[0] + h; gx += step) groundLine(P, gx, c[1] - h, gx, c[1] + h);
    for (var gy = y0; gy <= c[1] + h; gy += step) groundLine(P, c[0] - h, gy, c[0] + h, gy);
    ctx.stroke();
    // Waypoints and the CoM path on the ground, the CoM itself at its height.
    if (data.waypoints) {
      ctx.strokeStyle = "#555"; ctx.setLineDash([6 * dpr, 4 * dpr]); ctx.beginPath();
      data.waypoints.forEach(function (w, i) {
        var p = P(w[0], w[1], groundZ(w[0], w[1])); if (i === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]);
      });
      ctx.stroke(); ctx.setLineDash([]); ctx.fillStyle = "#111";
      data.waypoints.forEach(function (w) { var p = P(w[0], w[1], groundZ(w[0], w[1])); ctx.fillRect(p[0] - 3 * dpr, p[1] - 3 * dpr, 6 * dpr, 6 * dpr); });
    }
    if (data.com) {
      ctx.strokeStyle = "#e07b00"; ctx.lineWidth = 2 * dpr; ctx.beginPath();
      for (var t = 0; t <= k; t++) {
        var q = P(data.com[t][0], data.com[t][1], groundZ(data.com[t][0], data.com[t][1]));
        if (t === 0) ctx.moveTo(q[0], q[1]); else ctx.lineTo(q[0], q[1]);
      }
      ctx.stroke();
      var cm = data.com[k], g = P(cm[0], cm[1], groundZ(cm[0], cm[1])), a = P(cm[0], cm[1], cm[2]);
      ctx.strokeStyle = "rgba(224,123,0,0.5)"; ctx.lineWidth = 1 * dpr; ctx.beginPath();
      ctx.moveTo(g[0], g[1]); ctx.lineTo(a[0], a[1]); ctx.stroke();
      ctx.fillStyle = "#e07b00"; ctx.beginPath(); ctx.arc(a[0], a[1], 4 * dpr, 0, 2 * Math.PI); ctx.fill();
    }
    // Obstacles of a planning scene: every face, far to near, translucent so the robot
    // behind one still shows (drawn before the robot, which is always on top).
    state.drawnObstacleFaces = 0;
    if (state.obstacles && obstacles.length) {
      var faces = [];
      obstacles.forEach(function (o) {
        var pv = o.vertices.map(function (v) { return P(v[0], v[1], v[2]); });
        o.faces.forEach(function (f) {
          var d = 0; f.forEach(function (vi) { d += pv[vi][2]; });
          // a cylinder's side quads are not outlined (only its rims are)
          faces.push([d / f.length, f.map(function (vi) { return pv[vi]; }), !(o.type === "cylinder" && f.length === 4)]);
        });
      });
      faces.sort(function (a, b) { return b[0] - a[0]; });
      ctx.lineWidth = 1 * dpr; ctx.strokeStyle = "rgba(60,60,70,0.8)"; ctx.fillStyle = "rgba(120,124,140,0.45)";
      faces.forEach(function (f) {
        ctx.beginPath();
        f[1].forEach(function (p, i) { if (i === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]); });
        ctx.closePath(); ctx.fill(); if (f[2]) ctx.stroke();
      });
      state.drawnObstacleFaces = faces.length;
    }
    // Target cloud of a morph.
    if (data.target_points) {
      ctx.fillStyle = "rgba(214,39,40,0.45)";
      data.target_points.forEach(function (pt) { var p = P(pt[0], pt[1], pt[2]); ctx.fillRect(p[0] - dpr, p[1] - dpr, 2.5 * dpr, 2.5 * dpr); });
    }
    // Actuators, far to near so nearer ones cover farther ones.
    var pos = data.positions[k], proj = new Array(n);
    for (var i = 0; i < n; i++) proj[i] = P(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
    var order = new Array(m);
    for (var e = 0; e < m; e++) order[e] = e;
    var depth = function (e) { return proj[data.edges[e][0]][2] + proj[data.edges[e][1]][2]; };
    order.sort(function (a, b) { return depth(b) - depth(a); });
    var values = state.color === "rate" ? data.length_rates[k] : state.color === "force" ? data.axial_force[k] : data.lengths[k];
    ctx.lineCap = "round";
    ctx.lineWidth = Math.max(1.5, 2.5 * state.zoom) * dpr;
    for (var oi = 0; oi < m; oi++) {
      var ei = order[oi], u = proj[data.edges[ei][0]], v = proj[data.edges[ei][1]];
      ctx.strokeStyle = colourOf(state.color, values[ei]);
      ctx.beginPath(); ctx.moveTo(u[0], u[1]); ctx.lineTo(v[0], v[1]); ctx.stroke();
    }
    var contacts = data.contacts ? data.contacts[k] : null;
    for (var vi = 0; vi < n; vi++) {
      ctx.fillStyle = contacts && contacts[vi] ? "#d62728" : "#222";
      ctx.beginPath(); ctx.arc(proj[vi][0], proj[vi][1], (contacts && contacts[vi] ? 3.5 : 2.5) * dpr, 0, 2 * Math.PI); ctx.fill();
    }
    ctx.restore();
    label.textContent = "t = " + data.time[k].toFixed(3) + " s   frame " + (data.frames[k]) + " of " +
      (data.source_frames - 1) + (state.playing ? "   (playing)" : "");
    if (slider.value !== String(k)) slider.value = String(k);
    drawColorbar();
    state.drawnFrame = k; state.drawCount += 1;
  }

  function drawColorbar() {
    var c = data.color[state.color], W = bar.width, H = bar.height;
    barCtx.clearRect(0, 0, W, H);
    var x0 = 8, bw = W - 16, top = 22, bh = H - 48;
    for (var y = 0; y < bh; y++) { barCtx.fillStyle = colourOf(state.color, c.max - (c.max - c.min) * y / (bh - 1)); barCtx.fillRect(x0, top + y, bw, 1); }
    barCtx.strokeStyle = "#333"; barCtx.strokeRect(x0, top, bw, bh);
    barCtx.fillStyle = "#222"; barCtx.font = "11px sans-serif"; barCtx.textAlign = "center";
    barCtx.fillText(c.max.toPrecision(3), W / 2, top - 6);
    barCtx.fillText(c.min.toPrecision(3), W / 2, top + bh + 14);
    document.getElementById("colorbar-label").textContent = c.label;
  }

  function resize() {
    var dpr = window.devicePixelRatio || 1, r = canvas.getBoundingClientRect();
    canvas.width = Math.max(1, Math.round(r.width * dpr)); canvas.height = Math.max(1, Math.round(r.height * dpr));
    draw();
  }

  function setFrame(k) {
    k = Math.max(0, Math.min(T - 1, Math.round(Number(k)) || 0));
    state.frame = k; draw(); return state.drawnFrame;
  }
  function tick(now) {
    if (!state.playing) return;
    if (state.lastTick) state.acc += (now - state.lastTick) / 1000 * data.fps;
    state.lastTick = now;
    if (state.acc >= 1) {
      var steps = Math.floor(state.acc); state.acc -= steps;
      var next = state.frame + steps;
      if (next > T - 1) next = 0;  // loop
      setFrame(next);
    }
    requestAnimationFrame(tick);
  }
  function play() { if (state.playing) return; state.playing = true; state.lastTick = 0; state.acc = 0; playBtn.textContent = "Pause"; requestAnimationFrame(tick); }
  function pause() { state.playing = false; playBtn.textContent = "Play"; draw(); }

  slider.addEventListener("input", function () { setFrame(slider.value); });
  playBtn.addEventListener("click", function () { if (state.playing) pause(); else play(); });
  colorSel.addEventListener("change", function () { state.color = colorSel.value; draw(); });
  followBox.addEventListener("change", function () { state.follow = followBox.checked; draw(); });
  var obstacleBox = document.getElementById("obstacles");
  if (!obstacles.length) obstacleBox.parentNode.style.display = "none";
  obstacleBox.checked = state.obstacles;
  obstacleBox.addEventListener("change", function () { state.obstacles = obstacleBox.checked; draw(); });
  document.getElementById("reset").addEventListener("click", function () { state.az = -0.9; state.el = 0.45; state.zoom = 1; draw(); });
  var drag = null;
  canvas.addEventListener("pointerdown", function (ev) { drag = [ev.clientX, ev.clientY]; canvas.setPointerCapture(ev.pointerId); });
  canvas.addEventListener("pointermove", function (ev) {
    if (!drag) return;
    state.az -= (ev.clientX - drag[0]) * 0.01;
    state.el = Math.max(-1.5, Math.min(1.5, state.el + (ev.clientY - drag[1]) * 0.01));
    drag = [ev.clientX, ev.clientY]; draw();
  });
  canvas.addEventListener("pointerup", function () { drag = null; });
  canvas.addEventListener("wheel", function (ev) {
    ev.preventDefault(); state.zoom = Math.max(0.1, Math.min(20, state.zoom * Math.exp(-ev.deltaY * 0.001))); draw();
  }, { passive: false });
  document.addEventListener("keydown", function (ev) {
    if (ev.target && ev.target.tagName === "SELECT") return;
    if (ev.key === " ") { ev.preventDefault(); if (state.playing) pause(); else play(); }
    else if (ev.key === "ArrowRight") setFrame(state.frame + 1);
    else if (ev.key === "ArrowLeft") setFrame(state.frame - 1);
  });
  window.addEventListener("resize", resize);

  // FNV-1a over the canvas pixels: lets a test see that a different frame was drawn.
  function canvasHash() {
    var px = ctx.getImageData(0, 0, canvas.width, canvas.height).data, h = 0x811c9dc5;
    for (var i = 0; i < px.length; i += 7) { h ^= px[i]; h = Math.imul(h, 0x01000193) >>> 0; }
    return h.toString(16);
  }

  // What the page draws of the scene: each obstacle's kind, vertex and face count and its
  // bounds from the vertices it draws (a test compares them with the scene).
  function sceneObjects() {
    return obstacles.map(function (o) {
      var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      o.vertices.forEach(function (v) { for (var d = 0; d < 3; d++) { lo[d] = Math.min(lo[d], v[d]); hi[d] = Math.max(hi[d], v[d]); } });
      return { type: o.type, index: o.index, vertices: o.vertices.length, faces: o.faces.length, lo: lo, hi: hi };
    });
  }

  window.larkitViewer = {
    data: data,
    sceneObjects: sceneObjects,
    groundZ: groundZ,
    setObstacles: function (on) { state.obstacles = !!on; obstacleBox.checked = state.obstacles; draw(); },
    project: function (x, y, z) { return camera(state.frame)(x, y, z); },
    get drawnObstacleFaces() { return state.drawnObstacleFaces; },
    setFrame: setFrame,
    getFrame: function () { return state.frame; },
    play: play, pause: pause,
    isPlaying: function () { return state.playing; },
    setColor: function (mode) { if (!data.color[mode]) throw new Error("unknown colour mode " + mode); state.color = mode; colorSel.value = mode; draw(); },
    setView: function (az, el, zoom) { state.az = az; state.el = el; if (zoom) state.zoom = zoom; draw(); },
    canvasHash: canvasHash,
    get drawnFrame() { return state.drawnFrame; },
    get drawCount() { return state.drawCount; },
  };
  resize();
})();
