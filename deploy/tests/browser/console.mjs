// The web console in a real browser: Debian's Chromium ($SWARM_CHROMIUM),
// driven through playwright-core (which never downloads a browser). Only the
// page's test hooks are used (console/assets/app.js lists them: ids and
// data- attributes, window.swarmConsole.worldToClient, window.consoleStats).
//
// Alert mode (two consoles of one deployment, A and B):
//   node console.mjs --a URL --b URL --waypoint X,Y --artifacts DIR [--alert r2-e1]
// A and B show the alert; a page opened on B after it was raised shows it
// too; A claims it; B sees it claimed by A's operator with every answer
// disabled; B's console is restarted (the script prints "console.mjs:
// restart B" and the harness does it) and B and C reconnect by themselves and
// show the claim again; A picks X,Y on the map and answers intervene_at; every
// page sees the alert closed as responded. Every step leaves a screenshot in DIR.
//
// Perf mode (one console, no clicks):
//   node console.mjs --perf URL --seconds 10 --artifacts DIR
// Opens the page, waits for the frame stream to flow, then counts frames
// for the given wall seconds (once per second, so a stall shows).
//
// Both modes write DIR/result.json (window.consoleStats of every page, with
// lag and render p50/p99) and exit 0; any failed step exits 1 naming the
// step, what went wrong and each page's #error and #conn.

import { chromium } from 'playwright-core';
import fs from 'node:fs';
import path from 'node:path';
import { parseArgs } from 'node:util';

const { values: opt } = parseArgs({
  options: {
    a: { type: 'string' },
    b: { type: 'string' },
    waypoint: { type: 'string' },
    alert: { type: 'string', default: 'r2-e1' },
    operator: { type: 'string', default: 'alice' },
    perf: { type: 'string' },
    seconds: { type: 'string', default: '10' },
    artifacts: { type: 'string' },
  },
  strict: true,
});

/** How long the alert may take to show once the pages are open (ms). */
const ALERT_SHOWS = 30_000;
/** How long one reaction of a page (to a click, to a frame) may take (ms). */
const REACTS = 10_000;
/** How long a console's server may take to answer its first request (ms). */
const SERVES = 20_000;

/** The line (on stderr) that asks the harness to restart B's console. */
const RESTART_B = 'console.mjs: restart B';

const pages = {};
const errors = {};
let browser;

function die(message) {
  console.error(`console.mjs: ${message}`);
  process.exit(2);
}

if (!opt.artifacts) die('--artifacts DIR is required');
if (!process.env.SWARM_CHROMIUM) die('SWARM_CHROMIUM is not set (the path of Chromium, e.g. /usr/bin/chromium)');
fs.mkdirSync(opt.artifacts, { recursive: true });

/** p-quantile of numbers (nearest rank), null when there are none. */
function quantile(xs, p) {
  const v = xs.filter(Number.isFinite).sort((x, y) => x - y);
  if (v.length === 0) return null;
  return v[Math.min(v.length - 1, Math.max(0, Math.ceil(p * v.length) - 1))];
}

/** A page's window.consoleStats, summarised. */
async function stats(page) {
  const s = await page.evaluate(() => window.consoleStats ?? null);
  if (!s) return null;
  const lag = Array.isArray(s.lagMs) ? s.lagMs : [];
  const render = Array.isArray(s.renderMs) ? s.renderMs : [];
  return {
    frames: s.frames,
    lastSeq: s.lastSeq,
    // Not in the contract; reported when the page keeps them.
    received: s.received ?? null,
    coalesced: s.coalesced ?? null,
    lag_ms: { p50: quantile(lag, 0.5), p99: quantile(lag, 0.99), n: lag.length },
    render_ms: { p50: quantile(render, 0.5), p99: quantile(render, 0.99), n: render.length },
  };
}

function writeResult(result) {
  fs.writeFileSync(path.join(opt.artifacts, 'result.json'), JSON.stringify(result, null, 2) + '\n');
}

async function shot(name, file) {
  await pages[name].screenshot({ path: path.join(opt.artifacts, file), fullPage: true });
}

/** What a page shows of its state, for a failure message. */
async function describe(name) {
  const page = pages[name];
  const text = async (sel, attr) => {
    try {
      const el = page.locator(sel).first();
      if ((await el.count()) === 0) return '(absent)';
      return attr ? await el.getAttribute(attr, { timeout: 1000 }) : await el.innerText({ timeout: 1000 });
    } catch (e) {
      return `(unreadable: ${e.message.split('\n')[0]})`;
    }
  };
  const lines = [
    `  page ${name} (${page.url()}): #conn data-state=${await text('#conn', 'data-state')}, #error: ${JSON.stringify(await text('#error'))}`,
  ];
  for (const e of errors[name].slice(-5)) lines.push(`    page ${name} said: ${e}`);
  return lines.join('\n');
}

/** Runs one named step; on failure says which and what the pages show, then exits 1. */
async function run(name, body) {
  const t0 = Date.now();
  try {
    const r = await body();
    console.error(`console.mjs: ok   ${name} (${Date.now() - t0} ms)`);
    return r;
  } catch (e) {
    const details = [];
    for (const p of Object.keys(pages)) {
      details.push(await describe(p));
      try {
        await shot(p, `failed-${p}.png`);
      } catch { /* the page may be gone; the message matters more */ }
    }
    // Playwright colours its call logs; the test prints them as plain text.
    const message = String(e.message).replace(/\x1b\[[0-9;]*m/g, '');
    console.error(`console.mjs: FAILED step "${name}": ${message.split('\n').slice(0, 6).join('\n  ')}\n${details.join('\n')}`);
    writeResult({ ok: false, failed_step: name, error: message, pages: await allStats() });
    await browser?.close().catch(() => {});
    process.exit(1);
  }
}

async function allStats() {
  const out = {};
  for (const [name, page] of Object.entries(pages)) {
    try {
      out[name] = await stats(page);
    } catch {
      out[name] = null;
    }
  }
  return out;
}

/** Opens `url` in a page of its own context (its own EventSource connection), retrying while the server is not up yet. */
async function open(name, url) {
  const context = await browser.newContext({ viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  errors[name] = [];
  page.on('pageerror', (e) => errors[name].push(`uncaught: ${e.message}`));
  page.on('console', (m) => {
    if (m.type() === 'error') errors[name].push(`console.error: ${m.text()}`);
  });
  pages[name] = page;
  const until = Date.now() + SERVES;
  for (;;) {
    try {
      const response = await page.goto(url, { waitUntil: 'load', timeout: SERVES });
      if (!response || !response.ok()) throw new Error(`GET ${url} answered ${response?.status()}`);
      break;
    } catch (e) {
      if (Date.now() > until) throw e;
      await new Promise((r) => setTimeout(r, 250));
    }
  }
  await page.waitForFunction(() => window.swarmConsole && window.consoleStats, null, { timeout: REACTS });
  return page;
}

function launch() {
  const root = typeof process.getuid === 'function' && process.getuid() === 0;
  return chromium.launch({
    executablePath: process.env.SWARM_CHROMIUM,
    headless: true,
    args: [
      '--no-first-run',
      '--disable-background-networking',
      '--disable-component-update',
      '--disable-sync',
      '--disable-default-apps',
      '--no-default-browser-check',
      // Chromium's sandbox refuses to run as root (the container's test user).
      ...(root ? ['--no-sandbox'] : []),
    ],
  });
}

/** The alert's card on `page`. */
const card = (page, id) => page.locator(`[data-alert="${id}"]`);

async function alertMode() {
  if (!opt.a || !opt.b || !opt.waypoint) die('alert mode needs --a URL --b URL --waypoint X,Y');
  const waypoint = opt.waypoint.split(',').map(Number);
  if (waypoint.length !== 2 || !waypoint.every(Number.isFinite)) die(`--waypoint ${opt.waypoint}: expected X,Y`);
  const id = opt.alert;
  const who = opt.operator;
  const A = await run('open page A', () => open('a', opt.a));
  const B = await run('open page B', () => open('b', opt.b));

  await run(`A and B show alert ${id}`, async () => {
    await Promise.all([A, B].map((p) => card(p, id).waitFor({ state: 'visible', timeout: ALERT_SHOWS })));
    for (const [n, p] of [['A', A], ['B', B]]) {
      const state = await card(p, id).getAttribute('data-state');
      if (state !== 'open') throw new Error(`page ${n}: the new alert's data-state is ${state}, not open`);
    }
  });
  await run(`A shows the station's forecast and sideways offset on the bar of ${id}'s robot`, async () => {
    const robot = /^r(\d+)-/.exec(id)?.[1];
    if (!robot) throw new Error(`alert id ${id} names no robot`);
    const bar = A.locator(`[data-bar="${robot}"][data-p5]:not([data-p5=""])`);
    await bar.waitFor({ state: 'attached', timeout: REACTS });
    const p5 = Number(await bar.getAttribute('data-p5'));
    if (!(p5 >= 0 && p5 <= 1)) throw new Error(`robot ${robot}'s bar: data-p5=${p5}, not a probability`);
    // The sideways offset, beside it: a distance within the arena, named in the bar's title.
    const offset = await bar.getAttribute('data-offset');
    if (offset === '' || !(Math.abs(Number(offset)) < 100)) {
      throw new Error(`robot ${robot}'s bar: data-offset=${offset}, not an offset in metres`);
    }
    const title = await bar.getAttribute('title');
    if (!/ m (left|right) of the path$/.test(title ?? '')) {
      throw new Error(`robot ${robot}'s bar title "${title}" does not say how far beside the path it is`);
    }
  });
  await run('screenshots of the alert', async () => {
    await shot('a', 'a-alert.png');
    await shot('b', 'b-alert.png');
  });

  const C = await run('open page C on B after the alert', () => open('c', opt.b));
  await run(`late page C shows alert ${id}`, async () => {
    await card(C, id).waitFor({ state: 'visible', timeout: REACTS });
    await shot('c', 'c-late.png');
  });

  await run(`A claims ${id}`, async () => {
    await card(A, id).locator('button[data-act="claim"]').click({ timeout: REACTS });
    await A.locator(`[data-alert="${id}"][data-state="claimed"][data-by="${who}"]`).waitFor({ timeout: REACTS });
  });
  await run(`B sees ${id} claimed by ${who}, its answers disabled`, async () => {
    const claimed = B.locator(`[data-alert="${id}"][data-state="claimed"][data-by="${who}"]`);
    await claimed.waitFor({ timeout: REACTS });
    const buttons = await claimed.locator('button[data-response]').evaluateAll((bs) =>
      bs.map((b) => ({ response: b.dataset.response, disabled: b.disabled })));
    if (buttons.length === 0) throw new Error('the claimed card on B has no button[data-response]');
    const enabled = buttons.filter((b) => !b.disabled).map((b) => b.response);
    if (enabled.length > 0) throw new Error(`B may still answer an alert ${who} holds: ${enabled.join(', ')} enabled`);
    const claim = await claimed.locator('button[data-act="claim"]').evaluateAll((bs) => bs.map((b) => b.disabled));
    if (claim.some((d) => !d)) throw new Error('B may still claim an alert claimed by someone else');
    await shot('b', 'b-claimed.png');
  });

  // The harness restarts B's console when it reads this line: B and C must
  // notice, reconnect by themselves and resynchronise (a fresh init, the
  // restarted console's alert snapshot) to the alert still claimed by A's operator.
  await run(`B's console restarts; B and C reconnect and show ${id} claimed by ${who} again`, async () => {
    console.error(RESTART_B);
    for (const page of [B, C]) {
      await page.locator('#events', { hasText: 'lost the console stream' }).waitFor({ timeout: SERVES });
      await page.locator('#conn[data-state="open"]').waitFor({ state: 'attached', timeout: SERVES });
      await page.locator(`[data-alert="${id}"][data-state="claimed"][data-by="${who}"]`).waitFor({ timeout: SERVES });
    }
    await shot('b', 'b-reconnected.png');
  });

  await run(`A picks (${waypoint}) on the map`, async () => {
    const at = await A.evaluate(([x, y]) => window.swarmConsole.worldToClient(x, y), waypoint);
    if (!at || !Number.isFinite(at.x) || !Number.isFinite(at.y)) {
      throw new Error(`worldToClient(${waypoint}) gave ${JSON.stringify(at)}`);
    }
    const hit = await A.evaluate(({ x, y }) => {
      const el = document.elementFromPoint(x, y);
      const map = document.getElementById('map');
      return { inMap: !!(el && map && map.contains(el)), what: el ? el.outerHTML.slice(0, 120) : null };
    }, at);
    if (!hit.inMap) throw new Error(`client point (${at.x}, ${at.y}) of (${waypoint}) is not on #map but on ${hit.what}`);
    await A.mouse.click(at.x, at.y);
    await A.locator('#pick').waitFor({ state: 'attached', timeout: REACTS });
    await shot('a', 'a-picked.png');
  });
  await run(`A answers ${id} intervene_at`, async () => {
    await card(A, id).locator('button[data-response="intervene_at"]').click({ timeout: REACTS });
  });

  for (const [name, page] of [['a', A], ['b', B], ['c', C]]) {
    await run(`page ${name.toUpperCase()} shows ${id} responded`, async () => {
      await card(page, id).waitFor({ state: 'detached', timeout: REACTS });
      await page.locator(`[data-closed="${id}"][data-state="responded"]`).waitFor({ state: 'attached', timeout: REACTS });
      await shot(name, `${name}-responded.png`);
    });
  }
  const result = { ok: true, mode: 'alert', alert: id, waypoint, pages: await allStats() };
  writeResult(result);
  console.log(JSON.stringify(result));
}

async function perfMode() {
  const seconds = Number(opt.seconds);
  if (!(seconds > 0)) die(`--seconds ${opt.seconds}: expected a positive number`);
  const P = await run('open the page', () => open('p', opt.perf));
  await run('frames flow', () =>
    P.waitForFunction(() => window.consoleStats.frames >= 3, null, { timeout: ALERT_SHOWS, polling: 100 }));
  const perSecond = [];
  const first = await run(`count frames for ${seconds} s`, async () => {
    const begin = { frames: await P.evaluate(() => window.consoleStats.frames), at: Date.now() };
    let last = begin.frames;
    for (let i = 0; i < Math.round(seconds); i++) {
      await P.waitForTimeout(1000);
      const now = await P.evaluate(() => window.consoleStats.frames);
      perSecond.push(now - last);
      last = now;
    }
    return { ...begin, end: last, wall_s: (Date.now() - begin.at) / 1000 };
  });
  await run('screenshot', () => shot('p', 'perf.png'));
  const frames = first.end - first.frames;
  const result = {
    ok: true,
    mode: 'perf',
    wall_s: first.wall_s,
    frames,
    frames_per_s: frames / first.wall_s,
    frames_each_second: perSecond,
    pages: await allStats(),
  };
  writeResult(result);
  console.log(JSON.stringify(result));
}

browser = await run('launch Chromium', launch);
console.error(`console.mjs: Chromium ${browser.version()} from ${process.env.SWARM_CHROMIUM}`);
await (opt.perf ? perfMode() : alertMode());
await browser.close();
