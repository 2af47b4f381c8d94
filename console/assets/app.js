// swarm-hddm web console page: follows the server's stream (init + frames over EventSource),
// draws the arena, the robots, their decision evidence and the open alerts, and sends the
// operator's actions. The contract with the server (routes, JSON shapes, the element ids and
// data-attributes the browser test uses) is described in docs/ARCHITECTURE.md ("Web console"); nothing here reaches any
// address other than the page's own origin.
"use strict";
(function () {
  // The SVG namespace, taken from the page's own map element (inline SVG in HTML gets it).
  const SVGNS = document.getElementById("map").namespaceURI;
  const TOKEN = new URLSearchParams(location.search).get("token");
  const TRAIL_CAP = 600;
  const LOG_CAP = 500;
  const STAT_CAP = 200;
  // The Z bar spans 0..BAR_SPAN x threshold so an overshoot stays visible past the mark.
  const BAR_SPAN = 1.25;
  const WARN_RATIO = 0.7;
  const RESPONSES = ["intervene_suggested", "intervene_at", "supervise", "cancel"];
  const RESPONSE_LABELS = {
    intervene_suggested: "Send to suggested waypoint",
    intervene_at: "Send to picked waypoint",
    supervise: "Supervise",
    cancel: "Cancel",
  };
  const TIER_RANK = { info: 1, warning: 2, error: 3 };
  const PALETTE = [
    "#2563eb", "#ea580c", "#16a34a", "#9333ea", "#0891b2",
    "#db2777", "#a16207", "#4f46e5", "#0d9488", "#65a30d",
  ];

  // The browser test's view of the page: frames = frames rendered (a burst of frames within
  // one animation frame renders only the latest), lastSeq = the seq of the last one rendered;
  // received, coalesced, inits and badMessages are counters for diagnosis.
  const stats = {
    frames: 0, lastSeq: null, lagMs: [], renderMs: [],
    received: 0, coalesced: 0, inits: 0, badMessages: 0,
  };
  window.consoleStats = stats;

  const $ = (id) => document.getElementById(id);
  const ui = {
    conn: $("conn"), connText: $("conn-text"), operator: $("operator"), scenario: $("scenario"),
    simtime: $("simtime"), horizon: $("horizon"), progress: $("progress-fill"),
    holdState: $("hold-state"), hold: $("hold"), releaseAll: $("release-all"),
    notice: $("notice"), error: $("error"), map: $("map"), mapWrap: $("map-wrap"),
    cursor: $("cursor"), ended: $("ended-banner"), pickText: $("pick-text"),
    pickClear: $("pick-clear"), bars: $("bars"), barsHot: $("bars-hot"),
    barsSummary: $("bars-summary"),
    alerts: $("alerts"), alertsCount: $("alerts-count"), mineCount: $("mine-count"),
    closed: $("closed"), events: $("events"), eventsScroll: $("events-scroll"),
    followText: $("log-follow"),
    layers: {
      bg: $("layer-bg"), grid: $("layer-grid"), obstacles: $("layer-obstacles"),
      trails: $("layer-trails"), goals: $("layer-goals"), tasks: $("layer-tasks"),
      alerts: $("layer-alerts"), robots: $("layer-robots"), pick: $("layer-pick"),
    },
  };

  // Everything that an init resets.
  let world = null; // {scenario, k (metres per pixel), minx, miny, maxx, maxy}
  let robots = new Map(); // id -> map elements + trail state
  let bars = new Map(); // id -> bar row elements
  let cards = new Map(); // alert id -> card elements
  let suggests = new Map(); // alert id -> suggested-waypoint marker
  let closedSig = "";
  let focusRobot = null;

  // Survives a resync.
  let pick = null; // [x, y] world, valid at the time it was picked
  let pickOk = false; // whether pick passes the page's check (only then is it sent)
  let pickEl = null;
  let lastEventSeq = -Infinity;
  let eventResync = false;
  let es = null;
  let retryTimer = 0;
  let ended = false;
  let pendingFrame = null;
  let rafId = 0;
  const busy = new Set(); // alert ids (or "hold") with a request in flight

  // ---------- small helpers ----------

  function num(v) {
    return typeof v === "number" && Number.isFinite(v);
  }
  function fmt(v, digits) {
    return num(v) ? v.toFixed(digits === undefined ? 1 : digits) : "—";
  }
  function pt(p) {
    return Array.isArray(p) && num(p[0]) && num(p[1]);
  }
  function fmtPt(p, digits) {
    return pt(p) ? "(" + fmt(p[0], digits) + ", " + fmt(p[1], digits) + ")" : "—";
  }
  function colorFor(id) {
    if (id >= 1 && id <= PALETTE.length) return PALETTE[id - 1];
    return "hsl(" + ((id * 137.508) % 360).toFixed(0) + " 62% 42%)";
  }
  // Attribute / text / class writes that skip the DOM when nothing changed, so a frame that
  // moves one robot costs one attribute write, not a hundred.
  function attr(node, name, value) {
    const c = node.__c || (node.__c = {});
    const v = String(value);
    if (c[name] !== v) {
      c[name] = v;
      node.setAttribute(name, v);
    }
  }
  function text(node, value) {
    const v = String(value);
    if (node.__t !== v) {
      node.__t = v;
      node.textContent = v;
    }
  }
  function cls(node, name, on) {
    const c = node.__k || (node.__k = {});
    if (c[name] !== on) {
      c[name] = on;
      node.classList.toggle(name, on);
    }
  }
  function svg(tag, attrs, parent) {
    const n = document.createElementNS(SVGNS, tag);
    for (const k in attrs) n.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(n);
    return n;
  }
  function html(tag, className, parent, content) {
    const n = document.createElement(tag);
    if (className) n.className = className;
    if (content !== undefined) n.textContent = content;
    if (parent) parent.appendChild(n);
    return n;
  }
  function clear(node) {
    while (node.firstChild) node.removeChild(node.firstChild);
  }
  function pushStat(list, v) {
    list.push(v);
    if (list.length > STAT_CAP) list.splice(0, list.length - STAT_CAP);
  }
  function authHeaders(extra) {
    const h = Object.assign({}, extra || {});
    if (TOKEN) h.Authorization = "Bearer " + TOKEN;
    return h;
  }

  // ---------- world <-> screen ----------
  // The SVG user space is the world in metres with y negated (world y is up, SVG y is down);
  // the viewBox letterboxes the arena, and getScreenCTM() gives the live mapping to client
  // pixels whatever the layout, zoom or scroll.

  function worldToClient(x, y) {
    const m = ui.map.getScreenCTM();
    if (!m) return { x: NaN, y: NaN };
    const p = new DOMPoint(x, -y).matrixTransform(m);
    return { x: p.x, y: p.y };
  }
  function clientToWorld(cx, cy) {
    const m = ui.map.getScreenCTM();
    if (!m) return null;
    const p = new DOMPoint(cx, cy).matrixTransform(m.inverse());
    return [p.x, -p.y];
  }
  window.swarmConsole = {
    worldToClient,
    clientToWorld,
    get pick() {
      return pick ? pick.slice() : null;
    },
    get pickValid() {
      return pickOk;
    },
  };

  // Why the station would refuse this waypoint, or null when it is acceptable.
  function waypointProblem(p) {
    if (!world) return "no scenario yet";
    const s = world.scenario;
    if (!pt(p)) return "waypoint is not a finite point";
    if (p[0] < world.minx || p[0] > world.maxx || p[1] < world.miny || p[1] > world.maxy) {
      return "waypoint " + fmtPt(p, 2) + " is outside the arena " +
        fmtPt([world.minx, world.miny]) + "–" + fmtPt([world.maxx, world.maxy]);
    }
    const d = num(s.safety_distance) ? s.safety_distance : 0;
    const obstacles = Array.isArray(s.obstacles) ? s.obstacles : [];
    for (let i = 0; i < obstacles.length; i++) {
      const o = obstacles[i];
      if (!o || !pt(o.position)) continue;
      const dist = Math.hypot(p[0] - o.position[0], p[1] - o.position[1]);
      if (dist <= d) {
        return "waypoint " + fmtPt(p, 2) + " is " + dist.toFixed(2) + " m from obstacle " +
          (i + 1) + " at " + fmtPt(o.position) + ", within the safety distance " + d + " m";
      }
    }
    return null;
  }

  // ---------- map construction (on init) ----------
  // Geometry (arena, grid, obstacles, trails) is in metres; glyphs (markers, labels) are drawn
  // in screen pixels inside "translate(world point) scale(k)" groups, k = metres per pixel,
  // so they keep their size whatever the arena's extent or the window's. The viewBox is laid
  // out so that k is exact (see layoutMap) and is redone when the map is resized.

  const PAD = { l: 34, r: 12, t: 12, b: 24 }; // px around the arena, for the axis labels
  let placed = new Set(); // glyph groups with their world anchor in __wx/__wy

  function glyphTransform(x, y) {
    return "translate(" + x.toFixed(3) + " " + (-y).toFixed(3) + ") scale(" +
      world.k.toPrecision(5) + ")";
  }
  function place(el, x, y) {
    el.__wx = x;
    el.__wy = y;
    placed.add(el);
    attr(el, "transform", glyphTransform(x, y));
  }
  function glyph(parent, x, y, attrs) {
    const g = svg("g", attrs || {}, parent);
    place(g, x, y);
    return g;
  }

  function layoutMap() {
    if (!world) return;
    const W = ui.mapWrap.clientWidth, H = ui.mapWrap.clientHeight;
    if (W < 40 || H < 40) return;
    const w = world.maxx - world.minx, h = world.maxy - world.miny;
    // With this k the letterboxed ("meet") scale is exactly 1/k px per metre.
    const k = Math.max(w / Math.max(W - PAD.l - PAD.r, 20), h / Math.max(H - PAD.t - PAD.b, 20));
    attr(ui.map, "viewBox", [world.minx - PAD.l * k, -(world.maxy + PAD.t * k),
      w + (PAD.l + PAD.r) * k, h + (PAD.t + PAD.b) * k].map((v) => +v.toFixed(4)).join(" "));
    if (world.k && Math.abs(k - world.k) / world.k < 1e-4) return;
    world.k = k;
    for (const el of placed) {
      if (el.isConnected) attr(el, "transform", glyphTransform(el.__wx, el.__wy));
      else placed.delete(el);
    }
  }

  function buildMap(scenario) {
    for (const key in ui.layers) clear(ui.layers[key]);
    placed = new Set();
    pickEl = null;
    const a = scenario.arena || {};
    const min = pt(a.min) ? a.min : [0, 0];
    const max = pt(a.max) && a.max[0] > min[0] && a.max[1] > min[1] ? a.max
      : [min[0] + 10, min[1] + 10];
    const w = max[0] - min[0], h = max[1] - min[1];
    world = { scenario, k: 0, minx: min[0], miny: min[1], maxx: max[0], maxy: max[1] };
    layoutMap();
    if (!world.k) world.k = Math.max(w, h) / 800;
    svg("rect", { x: min[0], y: -max[1], width: w, height: h, class: "arena" }, ui.layers.bg);
    buildGrid(min, max);
    const obstacles = Array.isArray(scenario.obstacles) ? scenario.obstacles : [];
    const d = num(scenario.safety_distance) ? scenario.safety_distance : 0;
    obstacles.forEach((o, i) => {
      if (!o || !pt(o.position)) return;
      const g = svg("g", { class: "obstacle", "data-obstacle": i + 1 }, ui.layers.obstacles);
      const title = svg("title", {}, g);
      title.textContent = "obstacle " + (i + 1) + " at " + fmtPt(o.position, 2) +
        ", radius " + fmt(o.radius, 2) + " m, safety distance " + d + " m";
      if (d > 0) {
        svg("circle", { cx: o.position[0], cy: -o.position[1], r: d, class: "safety" }, g);
      }
      if (num(o.radius) && o.radius > 0) {
        svg("circle", { cx: o.position[0], cy: -o.position[1], r: o.radius, class: "obs" }, g);
      }
      // A dot of fixed size too, so a tiny obstacle is still visible.
      svg("circle", { r: 3, class: "obs-dot" }, glyph(g, o.position[0], o.position[1]));
    });
  }

  function buildGrid(min, max) {
    const span = Math.max(max[0] - min[0], max[1] - min[1]);
    let step = 1;
    while (span / step > 120) step *= 10;
    const major = step * 5;
    const isMajor = (v) => Math.abs(v / major - Math.round(v / major)) < 1e-6;
    let minor = "", majorPath = "";
    const g = ui.layers.grid;
    for (let x = Math.ceil(min[0] / step) * step; x <= max[0] + 1e-9; x += step) {
      const seg = "M" + +x.toFixed(4) + " " + -max[1] + "V" + -min[1];
      if (isMajor(x)) majorPath += seg;
      else minor += seg;
    }
    for (let y = Math.ceil(min[1] / step) * step; y <= max[1] + 1e-9; y += step) {
      const seg = "M" + min[0] + " " + +(-y).toFixed(4) + "H" + max[0];
      if (isMajor(y)) majorPath += seg;
      else minor += seg;
    }
    svg("path", { d: minor, class: "grid-minor" }, g);
    svg("path", { d: majorPath, class: "grid-major" }, g);
    const label = (x, y, dx, dy, anchor, s) => {
      const t = svg("text", { x: dx, y: dy, class: "axis", "text-anchor": anchor },
        glyph(g, x, y));
      t.textContent = s;
    };
    for (let x = Math.ceil(min[0] / major) * major; x <= max[0] + 1e-9; x += major) {
      label(x, min[1], 0, 15, "middle", String(+x.toFixed(3)));
    }
    for (let y = Math.ceil(min[1] / major) * major; y <= max[1] + 1e-9; y += major) {
      label(min[0], y, -6, 3.5, "end", String(+y.toFixed(3)));
    }
  }

  // ---------- robots on the map ----------

  function ensureRobot(id, goal) {
    let r = robots.get(id);
    if (r) return r;
    const color = colorFor(id);
    r = { id, color, trailN: 0, last: null, pos: null, vel: null };
    r.trail = svg("polyline", { class: "trail", stroke: color, points: "" }, ui.layers.trails);
    if (pt(goal)) {
      r.goal = glyph(ui.layers.goals, goal[0], goal[1], { class: "goal", "data-goal": id,
        stroke: color });
      svg("path", { d: "M-5 -5L5 5M-5 5L5 -5" }, r.goal);
      const t = svg("text", { x: 7, y: -5, fill: color, class: "goal-label" }, r.goal);
      t.textContent = String(id);
    }
    r.taskLine = svg("line", { class: "task-line", stroke: color, visibility: "hidden" },
      ui.layers.tasks);
    r.taskMark = svg("g", { class: "task-mark", visibility: "hidden" }, ui.layers.tasks);
    svg("path", { d: diamond(7), fill: color }, r.taskMark);
    r.g = svg("g", { class: "robot", "data-robot": id, transform: "translate(-1e6 0)" },
      ui.layers.robots);
    r.title = svg("title", {}, r.g);
    r.halo = svg("circle", { r: 15, class: "halo" }, r.g);
    r.head = svg("line", { x1: 0, y1: 0, x2: 0, y2: 0, class: "heading", stroke: color }, r.g);
    r.body = svg("circle", { r: 9.5, class: "body", fill: color, stroke: color }, r.g);
    r.label = svg("text", { class: "rlabel", "text-anchor": "middle", y: 3.6 }, r.g);
    r.label.textContent = String(id);
    r.g.addEventListener("mouseenter", () => {
      robotTitle(r);
      setFocus(id);
    });
    r.g.addEventListener("mouseleave", () => setFocus(null));
    robots.set(id, r);
    return r;
  }

  function diamond(s) {
    return "M0 " + -s + "L" + s + " 0L0 " + s + "L" + -s + " 0Z";
  }

  function seedTrail(r, points) {
    if (!Array.isArray(points)) return;
    const list = points.filter(pt).slice(-TRAIL_CAP);
    attr(r.trail, "points", list.map((p) => +p[0].toFixed(3) + "," + +(-p[1]).toFixed(3))
      .join(" "));
    r.trailN = list.length;
    if (list.length) {
      r.last = list[list.length - 1];
      placeRobot(r, r.last, null);
    }
  }

  // Appends through the live SVGPointList so a long trail is not re-serialised every frame.
  function appendTrail(r, p) {
    if (r.last && Math.hypot(p[0] - r.last[0], p[1] - r.last[1]) < 0.02) return;
    r.last = p;
    const list = r.trail.points;
    const q = ui.map.createSVGPoint();
    q.x = p[0];
    q.y = -p[1];
    list.appendItem(q);
    r.trailN++;
    while (r.trailN > TRAIL_CAP) {
      list.removeItem(0);
      r.trailN--;
    }
  }

  function placeRobot(r, p, v) {
    r.pos = p;
    r.vel = v;
    place(r.g, p[0], p[1]);
    const sp = pt(v) ? Math.hypot(v[0], v[1]) : 0;
    if (sp > 0.02) {
      // Heading tick in px: longer when faster, saturating at 2 m/s.
      const len = 9.5 + 3 + Math.min(sp, 2) * 6;
      attr(r.head, "x2", (v[0] / sp * len).toFixed(2));
      attr(r.head, "y2", (-v[1] / sp * len).toFixed(2));
    } else {
      attr(r.head, "x2", 0);
      attr(r.head, "y2", 0);
    }
  }

  function renderRobots(f, alertTier) {
    const list = Array.isArray(f.robots) ? f.robots : [];
    for (const s of list) {
      if (!s || !num(s.id)) continue;
      const r = ensureRobot(s.id, null);
      if (pt(s.position)) {
        placeRobot(r, s.position, s.velocity);
        appendTrail(r, s.position);
      }
      cls(r.g, "holding", !!s.holding);
      cls(r.g, "lost", !!s.lost);
      cls(r.g, "arrived", !!s.goal_reached);
      cls(r.g, "focus", focusRobot === s.id);
      attr(r.g, "data-alert-tier", alertTier.get(s.id) || "");
      const running = s.human === "running" && pt(s.waypoint) && pt(s.position);
      attr(r.taskLine, "visibility", running ? "visible" : "hidden");
      attr(r.taskMark, "visibility", running ? "visible" : "hidden");
      if (running) {
        attr(r.taskLine, "x1", s.position[0].toFixed(3));
        attr(r.taskLine, "y1", (-s.position[1]).toFixed(3));
        attr(r.taskLine, "x2", s.waypoint[0]);
        attr(r.taskLine, "y2", -s.waypoint[1]);
        place(r.taskMark, s.waypoint[0], s.waypoint[1]);
      }
      r.state = s;
    }
  }

  // The tooltip is written when the pointer reaches the marker, not on every frame.
  function robotTitle(r) {
    const s = r.state;
    if (!s) return;
    const state = [s.lost ? "lost" : null, s.holding ? "holding" : null,
      s.goal_reached ? "goal reached" : null,
      s.human && s.human !== "idle" ? "task " + s.human : null].filter(Boolean).join(", ");
    text(r.title, "robot " + s.id + " at " + fmtPt(s.position, 2) + (state ? " — " + state : ""));
  }

  function renderSuggestions(alerts) {
    const seen = new Set();
    for (const a of alerts) {
      if (!a || !pt(a.suggested)) continue;
      seen.add(a.id);
      let m = suggests.get(a.id);
      if (!m) {
        m = svg("g", { class: "suggest", "data-suggest": a.id }, ui.layers.alerts);
        svg("path", { d: diamond(8) }, m);
        svg("title", {}, m).textContent = "suggested waypoint for " + a.id;
        suggests.set(a.id, m);
      }
      place(m, a.suggested[0], a.suggested[1]);
      attr(m, "data-tier", a.tier || "info");
    }
    for (const [id, m] of suggests) {
      if (!seen.has(id)) {
        m.remove();
        placed.delete(m);
        suggests.delete(id);
      }
    }
  }

  function setFocus(id) {
    focusRobot = id;
    for (const [rid, r] of robots) cls(r.g, "focus", rid === id);
    for (const [, c] of cards) cls(c.root, "focus", c.robot === id);
    for (const [rid, b] of bars) cls(b.root, "focus", rid === id);
  }

  // ---------- picked waypoint ----------

  // A point inside the arena is always shown as the pick (marked refused when it is within an
  // obstacle's safety distance); the intervene_at button only uses an accepted one.
  function setPick(p) {
    pick = p;
    pickOk = !!p && waypointProblem(p) === null;
    if (!p) {
      if (pickEl) {
        pickEl.remove();
        placed.delete(pickEl);
      }
      pickEl = null;
      text(ui.pickText, "no waypoint picked");
      cls(ui.pickText, "refused", false);
      ui.pickClear.disabled = true;
      refreshPickButtons();
      return;
    }
    if (!pickEl) {
      pickEl = svg("g", { id: "pick", class: "pick" }, ui.layers.pick);
      svg("circle", { r: 10, class: "pick-ring" }, pickEl);
      svg("circle", { r: 2.5, class: "pick-dot" }, pickEl);
      svg("path", { class: "pick-cross", d: "M-17 0H-6M6 0H17M0 -17V-6M0 6V17" }, pickEl);
      pickEl.__label = svg("text", { x: 13, y: -11, class: "pick-label" }, pickEl);
    }
    place(pickEl, p[0], p[1]);
    attr(pickEl, "data-x", p[0]);
    attr(pickEl, "data-y", p[1]);
    attr(pickEl, "data-valid", pickOk);
    cls(pickEl, "refused", !pickOk);
    text(pickEl.__label, fmtPt(p, 2) + (pickOk ? "" : " refused"));
    text(ui.pickText, (pickOk ? "picked " : "refused ") + fmtPt(p, 2));
    cls(ui.pickText, "refused", !pickOk);
    ui.pickClear.disabled = false;
    refreshPickButtons();
  }

  // Click events carry whole-pixel coordinates, pointer events fractional ones: the pick uses
  // the pointerup that made the click, so a click on worldToClient(x, y) picks (x, y).
  let lastUp = null;

  function onMapClick(ev) {
    if (!world) return;
    let cx = ev.clientX, cy = ev.clientY;
    if (lastUp && Math.abs(lastUp.x - cx) < 1 && Math.abs(lastUp.y - cy) < 1) {
      cx = lastUp.x;
      cy = lastUp.y;
    }
    lastUp = null;
    const w = clientToWorld(cx, cy);
    if (!w) return;
    const p = [Math.round(w[0] * 1000) / 1000, Math.round(w[1] * 1000) / 1000];
    const inside = p[0] >= world.minx && p[0] <= world.maxx && p[1] >= world.miny &&
      p[1] <= world.maxy;
    const why = waypointProblem(p);
    // A click in the margin outside the arena keeps the previous pick (likely a slip).
    if (inside) setPick(p);
    if (why) showError(why, "");
    else showNotice("waypoint picked at " + fmtPt(p, 2));
  }

  function onMapMove(ev) {
    if (!world) return;
    const w = clientToWorld(ev.clientX, ev.clientY);
    if (!w) return;
    const bad = waypointProblem(w) !== null;
    text(ui.cursor, "x " + w[0].toFixed(2) + "  y " + w[1].toFixed(2) + (bad ? "  ✕" : ""));
    cls(ui.mapWrap, "bad-spot", bad);
    cls(ui.cursor, "show", true);
  }

  // ---------- Z bars ----------

  function ensureBar(id) {
    let b = bars.get(id);
    if (b) return b;
    const root = html("div", "bar");
    root.setAttribute("data-bar", id);
    const idEl = html("span", "bar-id", root);
    const sw = html("i", "sw", idEl);
    sw.style.background = colorFor(id);
    html("span", "", idEl, "R" + id);
    const track = html("div", "track", root);
    const fill = html("div", "fill", track);
    const mark = html("div", "mark", track);
    mark.style.left = (100 / BAR_SPAN).toFixed(2) + "%";
    const val = html("span", "bar-val", root);
    const tags = html("span", "bar-tags", root);
    root.addEventListener("mouseenter", () => setFocus(id));
    root.addEventListener("mouseleave", () => setFocus(null));
    b = { root, fill, val, tags, w: -1 };
    fill.style.transform = "scaleX(0)";
    bars.set(id, b);
    // Keep rows sorted by robot id: re-append in order when a new one appears.
    [...bars.keys()].sort((x, y) => x - y).forEach((k) => ui.bars.appendChild(bars.get(k).root));
    return b;
  }

  function renderBars(f, robotState) {
    const list = Array.isArray(f.decisions) ? f.decisions : [];
    let near = 0, over = 0;
    for (const d of list) {
      if (!d || !num(d.id)) continue;
      const b = ensureBar(d.id);
      const ratio = num(d.z) && num(d.threshold) && d.threshold > 0 ? d.z / d.threshold : null;
      attr(b.root, "data-z", num(d.z) ? d.z : "");
      attr(b.root, "data-threshold", num(d.threshold) ? d.threshold : "");
      // scaleX, not width: the bar moves without a layout.
      const frac = ratio === null ? 0 : Math.max(0, Math.min(1, ratio / BAR_SPAN));
      if (Math.abs(frac - b.w) > 0.0005) {
        b.w = frac;
        b.fill.style.transform = "scaleX(" + frac.toFixed(4) + ")";
      }
      let level = "ok";
      if (ratio === null) level = "none";
      else if (ratio >= 1) level = "crit";
      else if (ratio > WARN_RATIO) level = "warn";
      if (level === "crit") over++;
      else if (level === "warn") near++;
      attr(b.root, "data-level", level);
      text(b.val, fmt(d.z, 2) + " / " + fmt(d.threshold, 2));
      // The station's forecast: how likely an alert within 5 s, and when.
      attr(b.root, "data-p5", num(d.p_within_5s) ? d.p_within_5s : "");
      // Beside the path is its own signal: pushed around an obstacle, not
      // held back by it.
      attr(b.root, "data-offset", num(d.sideways_offset) ? d.sideways_offset.toFixed(3) : "");
      b.root.title = (num(d.p_within_5s)
        ? "P(alert within 5 s) " + Math.round(100 * d.p_within_5s) + " %, ETA " +
          (num(d.eta_p50_s) ? fmt(d.eta_p50_s, 1) + " s" : "none")
        : "no forecast yet") +
        (num(d.sideways_offset)
          ? "; " + fmt(Math.abs(d.sideways_offset), 2) + " m " +
            (d.sideways_offset >= 0 ? "left" : "right") + " of the path"
          : "");
      const s = robotState.get(d.id);
      const tags = [];
      if (s && s.lost) tags.push("lost");
      else if (s && s.holding) tags.push("hold");
      if (s && s.human === "running") tags.push("task");
      if (s && s.goal_reached) tags.push("✓");
      if (num(d.p_within_5s) && d.p_within_5s >= 0.05 && !(ratio >= 1)) {
        tags.push("P5 " + Math.round(100 * d.p_within_5s) + "%" +
          (num(d.eta_p50_s) ? " ~" + fmt(d.eta_p50_s, 1) + "s" : ""));
      }
      if (num(d.episode) && d.episode > 0) {
        tags.push("e" + d.episode + (d.episode_open ? "" : "·"));
      }
      text(b.tags, tags.join(" "));
      cls(b.root, "closed-episode", d.episode_open === false);
    }
    renderHot(list);
    const parts = [];
    if (over) parts.push(over + " at threshold");
    if (near) parts.push(near + " near");
    text(ui.barsSummary, parts.join(" · "));
    cls(ui.barsSummary, "hot", over + near > 0);
  }

  // Robots past 70 % of their threshold, highest first, as chips above the (id-sorted) bars,
  // so the ones about to need help are in view even when the list is long.
  let hotSig = "";
  function renderHot(list) {
    const hot = list.filter((d) => d && num(d.z) && num(d.threshold) && d.threshold > 0 &&
      d.z / d.threshold > WARN_RATIO).sort((a, b) => b.z / b.threshold - a.z / a.threshold);
    const sig = hot.map((d) => d.id + (d.z >= d.threshold ? "!" : "")).join(",");
    if (sig === hotSig) return;
    hotSig = sig;
    const box = ui.barsHot;
    clear(box);
    box.hidden = hot.length === 0 || bars.size <= 8;
    if (box.hidden) return;
    html("span", "hot-label", box, "needs attention");
    for (const d of hot.slice(0, 12)) {
      const level = d.z >= d.threshold ? "crit" : "warn";
      const chip = html("button", "chip " + level, box, "R" + d.id);
      chip.type = "button";
      chip.title = "show R" + d.id + "'s bar";
      chip.addEventListener("click", () => {
        const b = bars.get(d.id);
        if (b) b.root.scrollIntoView({ block: "nearest" });
        setFocus(d.id);
      });
    }
    if (hot.length > 12) html("span", "hot-more", box, "+" + (hot.length - 12));
  }

  // ---------- alerts ----------

  function ensureCard(a) {
    let c = cards.get(a.id);
    if (c) return c;
    const root = html("article", "alert");
    root.setAttribute("data-alert", a.id);
    const head = html("div", "a-head", root);
    const tier = html("span", "tier", head);
    const robot = html("span", "a-robot", head);
    const sw = html("i", "sw", robot);
    sw.style.background = colorFor(a.robot);
    html("span", "", robot, "R" + a.robot);
    html("span", "a-id", head, a.id);
    const esc = html("span", "esc", head, "escalated");
    html("span", "spacer", head);
    const age = html("span", "a-age", head);
    const title = html("div", "a-title", root);
    const msg = html("div", "a-msg", root);
    const info = html("div", "a-info", root);
    const meta = html("div", "a-meta", root);
    const claim = html("span", "a-claim", meta);
    html("span", "spacer", meta);
    const claimBtn = html("button", "btn btn-small", meta, "Claim");
    claimBtn.type = "button";
    claimBtn.setAttribute("data-act", "claim");
    claimBtn.addEventListener("click", () => act(a.id, { action: "claim", alert: a.id }));
    const releaseBtn = html("button", "btn btn-small", meta, "Release");
    releaseBtn.type = "button";
    releaseBtn.setAttribute("data-act", "release");
    releaseBtn.addEventListener("click", () => act(a.id, { action: "release", alert: a.id }));
    const responses = html("div", "a-actions", root);
    root.addEventListener("mouseenter", () => setFocus(a.robot));
    root.addEventListener("mouseleave", () => setFocus(null));
    c = { root, tier, esc, age, title, msg, claim, info, claimBtn, releaseBtn, responses,
      robot: a.robot, allowedSig: null, buttons: new Map(), alert: a };
    cards.set(a.id, c);
    return c;
  }

  function buildResponses(c, a) {
    clear(c.responses);
    c.buttons.clear();
    const allowed = Array.isArray(a.allowed) ? a.allowed : [];
    for (const r of RESPONSES) {
      if (!allowed.includes(r)) continue;
      const b = html("button", "btn btn-small btn-primary", c.responses, RESPONSE_LABELS[r]);
      b.type = "button";
      b.setAttribute("data-response", r);
      if (r === "cancel") b.className = "btn btn-small btn-danger";
      b.addEventListener("click", () => respond(c.alert.id, r));
      c.buttons.set(r, b);
    }
    c.allowedSig = allowed.join(",");
  }

  function updateCard(c, a, t) {
    c.alert = a;
    const claimed = a.state === "claimed";
    const mine = !!a.mine;
    attr(c.root, "data-state", a.state || "open");
    attr(c.root, "data-by", a.by || "");
    attr(c.root, "data-tier", a.tier || "info");
    cls(c.root, "mine", mine);
    cls(c.root, "other", claimed && !mine);
    cls(c.root, "focus", focusRobot === a.robot);
    text(c.tier, (a.tier || "info").toUpperCase());
    if (c.esc.hidden !== !a.escalated) c.esc.hidden = !a.escalated;
    text(c.age, num(a.raised_at) && num(t) ? fmt(Math.max(0, t - a.raised_at), 1) + " s" : "—");
    text(c.title, a.title || a.cause || a.id);
    text(c.msg, a.message || "");
    let who = "unclaimed";
    if (claimed) who = "claimed by " + (mine ? "you" : a.by || "someone");
    if (claimed && num(a.until)) {
      who += " · lease until " + fmt(a.until, 1) + " s";
      if (num(t)) who += " (" + fmt(Math.max(0, a.until - t), 1) + " s left)";
    }
    text(c.claim, who);
    cls(c.claim, "by-you", mine);
    cls(c.claim, "by-other", claimed && !mine);
    text(c.info, (a.cause || "") + " · Z " + fmt(a.z, 2) + " / " + fmt(a.threshold, 2) +
      (pt(a.suggested) ? " · suggested " + fmtPt(a.suggested) : ""));
    const sig = Array.isArray(a.allowed) ? a.allowed.join(",") : "";
    if (sig !== c.allowedSig) buildResponses(c, a);
    enableCard(c);
  }

  // The protocol's enabling rules, plus "nothing while a request for this alert is in flight".
  function enableCard(c) {
    const a = c.alert;
    const claimed = a.state === "claimed";
    const mine = !!a.mine;
    const inFlight = busy.has(a.id);
    c.claimBtn.disabled = claimed || inFlight;
    c.releaseBtn.disabled = !mine || inFlight;
    for (const [r, b] of c.buttons) {
      let off = (claimed && !mine) || inFlight;
      if (r === "intervene_at") {
        off = off || !pickOk;
        attr(b, "title", pickOk ? "send R" + a.robot + " to " + fmtPt(pick, 2)
          : "pick a valid waypoint on the map first");
      } else if (r === "intervene_suggested") {
        const to = pt(a.suggested) ? "send R" + a.robot + " to " + fmtPt(a.suggested, 2) : "";
        attr(b, "title", to);
      }
      if (b.disabled !== off) b.disabled = off;
    }
    cls(c.root, "busy", inFlight);
  }

  function refreshPickButtons() {
    for (const [, c] of cards) enableCard(c);
  }

  function renderAlerts(f) {
    const list = (Array.isArray(f.alerts) ? f.alerts : []).filter((a) => a && a.id);
    const seen = new Set();
    let mine = 0;
    let prev = null;
    for (const a of list) {
      seen.add(a.id);
      const c = ensureCard(a);
      updateCard(c, a, f.t);
      if (a.mine) mine++;
      // Server order (oldest first); only move a card when it is out of place.
      const want = prev ? prev.nextSibling : ui.alerts.firstChild;
      if (want !== c.root) ui.alerts.insertBefore(c.root, want);
      prev = c.root;
    }
    for (const [id, c] of cards) {
      if (!seen.has(id)) {
        c.root.remove();
        cards.delete(id);
      }
    }
    let empty = ui.alerts.querySelector(".empty");
    if (list.length === 0 && !empty) html("div", "empty", ui.alerts, "no open alerts");
    if (list.length > 0 && empty) empty.remove();
    text(ui.alertsCount, list.length);
    cls(ui.alertsCount, "hot", list.length > 0);
    text(ui.mineCount, mine ? mine + " claimed by you" : "");
  }

  function renderClosed(f) {
    const list = (Array.isArray(f.closed) ? f.closed : []).filter((c) => c && c.id);
    const sig = list.map((c) => c.id + ":" + c.state + ":" + c.settled_at).join("|");
    if (sig === closedSig) return;
    closedSig = sig;
    clear(ui.closed);
    if (!list.length) {
      html("div", "empty", ui.closed, "none yet");
      return;
    }
    for (let i = list.length - 1; i >= 0; i--) {
      const c = list[i];
      const row = html("div", "closed");
      row.setAttribute("data-closed", c.id);
      row.setAttribute("data-state", c.state || "");
      html("span", "c-state", row, c.state || "?");
      html("span", "c-id", row, c.id);
      const parts = ["R" + c.robot];
      if (c.by) parts.push("by " + c.by);
      if (c.response && c.response !== "none") parts.push(c.response);
      parts.push("at " + fmt(c.settled_at, 1) + " s");
      html("span", "c-text", row, parts.join(" · "));
      ui.closed.appendChild(row);
    }
  }

  // ---------- event log ----------

  // The log follows its newest line unless the operator scrolled up. The scroll is done in a
  // task after the frame is painted, when layout is clean, so appending lines never forces a
  // layout in the middle of a render.
  let logFollow = true;
  let pinQueued = false;

  function pinLog() {
    pinQueued = false;
    if (logFollow) ui.eventsScroll.scrollTop = ui.eventsScroll.scrollHeight;
  }

  function logLine(t, level, msg, local) {
    const row = html("div", "ev lv-" + (level || "info") + (local ? " local" : ""));
    html("span", "ev-t", row, num(t) ? t.toFixed(2) : local ? "page" : "");
    html("span", "ev-lv", row, level === "warning" ? "WARN" : (level || "info").toUpperCase());
    html("span", "ev-x", row, msg);
    ui.events.appendChild(row);
    let extra = ui.events.childElementCount - LOG_CAP;
    while (extra-- > 0) ui.events.removeChild(ui.events.firstChild);
    if (logFollow && !pinQueued) {
      pinQueued = true;
      setTimeout(pinLog, 0);
    }
  }

  function renderEvents(f) {
    const list = (Array.isArray(f.events) ? f.events : []).filter((e) => e && num(e.seq));
    if (eventResync && list.length) {
      // After a reconnect the server's log may have restarted (a new console): start over
      // rather than showing nothing until its seq passes ours.
      const maxSeq = Math.max(...list.map((e) => e.seq));
      if (maxSeq < lastEventSeq) {
        clear(ui.events);
        lastEventSeq = -Infinity;
      }
      eventResync = false;
    }
    for (const e of list) {
      if (e.seq <= lastEventSeq) continue;
      lastEventSeq = e.seq;
      logLine(e.t, e.level, e.text || "", false);
    }
  }

  // ---------- frames ----------

  function render(f) {
    const t0 = performance.now();
    if (!world) return;
    const s = world.scenario;
    text(ui.simtime, fmt(f.t, 2) + " s");
    if (num(s.horizon) && s.horizon > 0 && num(f.t)) {
      const frac = Math.max(0, Math.min(1, f.t / s.horizon));
      ui.progress.style.width = (frac * 100).toFixed(1) + "%";
    }
    const holding = !!(f.hold && f.hold.holding);
    ui.holdState.hidden = !holding;
    cls(ui.hold, "active", holding);
    const alerts = (Array.isArray(f.alerts) ? f.alerts : []).filter((a) => a && a.id);
    const alertTier = new Map();
    for (const a of alerts) {
      const cur = alertTier.get(a.robot);
      if (!cur || (TIER_RANK[a.tier] || 0) > (TIER_RANK[cur] || 0)) alertTier.set(a.robot, a.tier);
    }
    const robotState = new Map();
    for (const r of Array.isArray(f.robots) ? f.robots : []) if (r) robotState.set(r.id, r);
    renderRobots(f, alertTier);
    renderSuggestions(alerts);
    renderBars(f, robotState);
    renderAlerts(f);
    renderClosed(f);
    renderEvents(f);
    if (f.ended && ui.ended.hidden) {
      ui.ended.hidden = false;
      logLine(null, "info", "the run ended; the console stream is closed", true);
    }
    stats.frames++;
    if (num(f.seq)) stats.lastSeq = f.seq;
    if (num(f.wall_ns)) pushStat(stats.lagMs, Date.now() - f.wall_ns / 1e6);
    pushStat(stats.renderMs, performance.now() - t0);
  }

  function flush() {
    rafId = 0;
    const f = pendingFrame;
    pendingFrame = null;
    if (f) render(f);
  }

  function onFrame(f) {
    if (!world) return; // the server always sends init first; a stray frame waits for it
    stats.received++;
    if (pendingFrame) stats.coalesced++;
    pendingFrame = f;
    if (f.ended) finish();
    if (!rafId) rafId = requestAnimationFrame(flush);
  }

  function applyInit(d) {
    stats.inits++;
    pendingFrame = null;
    const scenario = d && d.scenario ? d.scenario : {};
    text(ui.operator, d && d.operator ? d.operator : "");
    text(ui.scenario, scenario.name || "—");
    document.title = "swarm console" + (d && d.operator ? " — " + d.operator : "") +
      (scenario.name ? " · " + scenario.name : "");
    text(ui.horizon, num(scenario.horizon) ? " / " + scenario.horizon + " s" : "");
    robots = new Map();
    suggests = new Map();
    for (const [, c] of cards) c.root.remove();
    cards = new Map();
    clear(ui.bars);
    bars = new Map();
    closedSig = "";
    hotSig = "";
    buildMap(scenario);
    const list = Array.isArray(scenario.robots) ? scenario.robots : [];
    for (const r of list) if (r && num(r.id)) ensureRobot(r.id, r.goal);
    for (const r of list) {
      if (!r || !num(r.id)) continue;
      const rob = robots.get(r.id);
      if (pt(r.start)) placeRobot(rob, r.start, null);
      ensureBar(r.id);
    }
    const trails = Array.isArray(d && d.trails) ? d.trails : [];
    trails.forEach((tr, i) => seedTrail(ensureRobot(i + 1, null), tr));
    renderAlerts({ alerts: [] });
    renderClosed({ closed: [] });
    // A pick made before the resync stays if the (possibly new) scenario still accepts it.
    const keep = pick && !waypointProblem(pick) ? pick : null;
    pick = null;
    pickOk = false;
    setPick(keep);
    eventResync = lastEventSeq > -Infinity;
  }

  // ---------- connection ----------

  function setConn(state, label) {
    attr(ui.conn, "data-state", state);
    text(ui.connText, label || state);
  }

  function finish() {
    if (ended) return;
    ended = true;
    if (retryTimer) clearTimeout(retryTimer);
    if (es) es.close();
    es = null;
    setConn("ended", "ended");
  }

  function parse(ev) {
    try {
      return JSON.parse(ev.data);
    } catch (e) {
      stats.badMessages++;
      return null;
    }
  }

  function connect() {
    retryTimer = 0;
    if (ended) return;
    if (es) es.close();
    const url = "api/events" + (TOKEN ? "?token=" + encodeURIComponent(TOKEN) : "");
    const source = new EventSource(url);
    es = source;
    source.onopen = () => {
      if (es === source && !ended) setConn("open", "live");
    };
    source.onerror = () => {
      if (es !== source || ended) return;
      if (ui.conn.getAttribute("data-state") === "open") {
        logLine(null, "warning", "lost the console stream; reconnecting", true);
      }
      setConn("reconnecting", "reconnecting");
      if (source.readyState === EventSource.CLOSED && !retryTimer) {
        retryTimer = setTimeout(connect, 1000);
      }
    };
    source.addEventListener("init", (ev) => {
      if (es !== source || ended) return;
      const d = parse(ev);
      if (!d) return;
      setConn("open", "live");
      applyInit(d);
    });
    source.addEventListener("frame", (ev) => {
      if (es !== source || ended) return;
      const f = parse(ev);
      if (f) onFrame(f);
    });
  }

  // ---------- actions ----------

  function showError(msg, detail) {
    text(ui.error, msg);
    ui.error.title = detail || "";
    cls(ui.error.parentNode, "show", true);
    cls(ui.error.parentNode, "stale", false);
    text(ui.notice, "");
  }

  function showNotice(msg) {
    text(ui.notice, msg);
    cls(ui.error.parentNode, "stale", true);
  }

  async function post(body) {
    let res;
    try {
      res = await fetch("api/action", {
        method: "POST",
        headers: authHeaders({ "Content-Type": "application/json" }),
        body: JSON.stringify(body),
        cache: "no-store",
      });
    } catch (e) {
      return { ok: false, status: 0, data: { error: "network error: " + (e && e.message) } };
    }
    let data = null;
    try {
      data = await res.json();
    } catch (e) {
      data = null;
    }
    return { ok: res.ok, status: res.status, data: data || {} };
  }

  async function act(key, body) {
    if (busy.has(key)) return;
    busy.add(key);
    refreshBusy(key);
    const what = body.action + (body.response ? " " + body.response : "") +
      (body.alert ? " " + body.alert : "");
    try {
      const r = await post(body);
      if (r.ok && r.data.accepted !== false) {
        const msg = r.data.text || what + " accepted";
        showNotice(msg);
        logLine(null, "info", "accepted: " + msg, true);
      } else {
        const msg = r.data.error || "HTTP " + r.status;
        const detail = "HTTP " + r.status + (r.data.refusal ? " · " + r.data.refusal : "") +
          (r.data.by ? " · by " + r.data.by : "");
        showError(msg, detail);
        logLine(null, "error", what + " refused: " + msg + " (" + detail + ")", true);
      }
    } finally {
      busy.delete(key);
      refreshBusy(key);
    }
  }

  function refreshBusy(key) {
    const c = cards.get(key);
    if (c) enableCard(c);
    if (key === "hold") {
      ui.hold.disabled = busy.has("hold");
      ui.releaseAll.disabled = busy.has("hold");
    }
  }

  function respond(id, response) {
    const body = { action: "respond", alert: id, response };
    if (response === "intervene_at") {
      const why = pick ? waypointProblem(pick) : "pick a waypoint on the map first";
      if (why) {
        showError(why, "");
        return;
      }
      body.waypoint = pick.slice();
    }
    act(id, body);
  }

  // ---------- wiring ----------

  ui.map.addEventListener("pointerup", (ev) => {
    lastUp = { x: ev.clientX, y: ev.clientY };
  });
  ui.map.addEventListener("click", onMapClick);
  if (window.ResizeObserver) new ResizeObserver(layoutMap).observe(ui.mapWrap);
  else window.addEventListener("resize", layoutMap);
  ui.map.addEventListener("mousemove", onMapMove);
  ui.map.addEventListener("mouseleave", () => {
    cls(ui.cursor, "show", false);
    cls(ui.mapWrap, "bad-spot", false);
  });
  ui.pickClear.addEventListener("click", () => {
    setPick(null);
    showNotice("picked waypoint cleared");
  });
  document.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape" && pick) setPick(null);
  });
  ui.hold.addEventListener("click", () => act("hold", { action: "hold_all" }));
  ui.releaseAll.addEventListener("click", () => act("hold", { action: "release_all" }));
  ui.eventsScroll.addEventListener("scroll", () => {
    const box = ui.eventsScroll;
    logFollow = box.scrollHeight - box.scrollTop - box.clientHeight < 24;
    text(ui.followText, logFollow ? "following" : "paused (scroll to the bottom to follow)");
  });

  setConn("connecting", "connecting");
  connect();
})();
