// juicer-annotate's page: scrub an episode, mark bottleneck frames, save them to the dataset.
// Marks live here until saved (`s`); the server's copy is the dataset's `bottleneck` column.
"use strict";

const state = {
  episodes: [], // [{index, length, marks}] from /api/episodes
  token: "",
  pos: 0, // position in `episodes` (not the episode index)
  frame: 0,
  marks: new Map(), // episode index -> Set of frames, as edited here
  saved: new Map(), // the same, as last read from or written to the dataset
  proposals: new Map(),
  proposalNote: "computing proposals…",
  undo: [], // [{episode, changes: [{frame, was}]}], newest last
  saving: false,
};

const $ = (id) => document.getElementById(id);
const clamp = (x, lo, hi) => Math.min(Math.max(x, lo), hi);
const current = () => state.episodes[state.pos];
const marksOf = (map, ep) => map.get(ep) || new Set();
const toSets = (obj) => new Map(Object.entries(obj).map(([ep, frames]) => [Number(ep), new Set(frames)]));
const copySets = (map) => new Map([...map].map(([ep, frames]) => [ep, new Set(frames)]));
const sameSet = (a, b) => a.size === b.size && [...a].every((f) => b.has(f));

function isDirty() {
  return state.episodes.some((e) => !sameSet(marksOf(state.marks, e.index), marksOf(state.saved, e.index)));
}

async function api(path, options) {
  const response = await fetch(path, options);
  const body = await response.json().catch(() => ({}));
  if (!response.ok) throw new Error(body.error || `${response.status} ${response.statusText}`);
  return body;
}

function say(text, isError = false) {
  const message = $("message");
  message.textContent = text;
  message.classList.toggle("error", isError);
}

function frameUrl(ep, frame) {
  return `/api/frame?episode=${ep}&frame=${frame}&v=${state.token}`;
}

// Navigation -------------------------------------------------------------------------------------------

function seek(frame) {
  state.frame = clamp(frame, 0, current().length - 1);
  show();
}

function step(delta) {
  seek(state.frame + delta);
}

function changeEpisode(delta) {
  const pos = clamp(state.pos + delta, 0, state.episodes.length - 1);
  if (pos === state.pos) {
    say(delta > 0 ? "already at the last episode" : "already at the first episode");
    return;
  }
  state.pos = pos;
  state.frame = 0;
  show();
}

function jumpToFlag(direction) {
  const ep = current().index;
  const flags = [...marksOf(state.marks, ep), ...marksOf(state.proposals, ep)].sort((a, b) => a - b);
  const target = direction > 0 ? flags.find((f) => f > state.frame) : flags.reverse().find((f) => f < state.frame);
  if (target === undefined) say(`no mark or proposal ${direction > 0 ? "after" : "before"} this frame`);
  else seek(target);
}

// Editing ----------------------------------------------------------------------------------------------

function apply(ep, changes) {
  if (!changes.length) return false;
  const frames = new Set(marksOf(state.marks, ep));
  for (const { frame, now } of changes) {
    if (now) frames.add(frame);
    else frames.delete(frame);
  }
  state.marks.set(ep, frames);
  state.undo.push({ episode: ep, changes: changes.map(({ frame, now }) => ({ frame, was: !now })) });
  return true;
}

function setMark(on) {
  const ep = current().index;
  const isMarked = marksOf(state.marks, ep).has(state.frame);
  if (isMarked === on) say(on ? "already marked" : "not marked");
  else {
    apply(ep, [{ frame: state.frame, now: on }]);
    say(on ? `marked frame ${state.frame}` : `unmarked frame ${state.frame}`);
  }
  show();
}

function acceptProposals() {
  const ep = current().index;
  const marked = marksOf(state.marks, ep);
  const changes = [...marksOf(state.proposals, ep)].filter((f) => !marked.has(f)).map((frame) => ({ frame, now: true }));
  say(apply(ep, changes) ? `accepted ${changes.length} proposals` : "no proposals left to accept in this episode");
  show();
}

function undo() {
  const last = state.undo.pop();
  if (!last) {
    say("nothing to undo");
    return;
  }
  const frames = new Set(marksOf(state.marks, last.episode));
  for (const { frame, was } of last.changes) {
    if (was) frames.add(frame);
    else frames.delete(frame);
  }
  state.marks.set(last.episode, frames);
  // Show what was undone: go to its episode and frame.
  state.pos = state.episodes.findIndex((e) => e.index === last.episode);
  state.frame = last.changes[0].frame;
  say(`undid the change at frame ${state.frame}`);
  show();
}

async function save() {
  state.saving = true;
  say("saving…");
  const marks = Object.fromEntries(state.episodes.map((e) => [e.index, [...marksOf(state.marks, e.index)]]));
  try {
    const body = await api("/api/save", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ marks }),
    });
    state.saved = toSets(body.marks);
    state.marks = copySets(state.saved);
    const total = [...state.saved.values()].reduce((n, frames) => n + frames.size, 0);
    say(`saved ${total} marks to the dataset`);
  } catch (error) {
    say(`save failed: ${error.message}`, true);
  } finally {
    state.saving = false;
    show();
  }
}

// Display ----------------------------------------------------------------------------------------------

function tick(kind, frame, length) {
  const el = document.createElement("div");
  el.className = `tick ${kind}`;
  el.dataset.frame = frame;
  el.style.left = `${((frame + 0.5) / length) * 100}%`;
  el.style.width = `${100 / length}%`;
  return el;
}

function drawTimeline(ep, length) {
  const timeline = $("timeline");
  timeline.querySelectorAll(".tick").forEach((el) => el.remove());
  const saved = marksOf(state.saved, ep);
  for (const f of marksOf(state.proposals, ep)) timeline.append(tick("proposal", f, length));
  for (const f of marksOf(state.marks, ep)) timeline.append(tick(saved.has(f) ? "mark" : "mark unsaved", f, length));
  $("cursor").style.left = `${((state.frame + 0.5) / length) * 100}%`;
}

function show() {
  const { index: ep, length } = current();
  $("frame").src = frameUrl(ep, state.frame);
  for (const ahead of [1, 2, -1]) {
    const f = state.frame + ahead; // the likely next frames, decoded while this one is looked at
    if (f >= 0 && f < length) new Image().src = frameUrl(ep, f);
  }
  drawTimeline(ep, length);
  const marks = marksOf(state.marks, ep);
  const proposals = marksOf(state.proposals, ep);
  const status = $("status");
  status.dataset.episode = ep;
  status.dataset.frame = state.frame;
  status.dataset.dirty = isDirty();
  status.dataset.saving = state.saving;
  $("position").textContent = `episode ${ep} (${state.pos + 1}/${state.episodes.length}) · frame ${state.frame}/${length - 1}`;
  $("flags").innerHTML = "";
  if (marks.has(state.frame)) $("flags").append(Object.assign(document.createElement("span"), { className: "marked", textContent: "● bottleneck" }));
  if (proposals.has(state.frame)) $("flags").append(Object.assign(document.createElement("span"), { className: "proposal", textContent: " ○ proposed" }));
  $("summary").textContent = `${marks.size} marks, ${proposals.size} proposals here · ${isDirty() ? "unsaved changes" : "all saved"} · ${state.proposalNote}`;
}

// Start-up ---------------------------------------------------------------------------------------------

const KEYS = {
  ArrowRight: (e) => step(e.shiftKey ? 10 : 1),
  ArrowLeft: (e) => step(e.shiftKey ? -10 : -1),
  Home: () => seek(0),
  End: () => seek(Infinity),
  "]": () => jumpToFlag(1),
  "[": () => jumpToFlag(-1),
  n: () => changeEpisode(1),
  p: () => changeEpisode(-1),
};
const EDIT_KEYS = { m: () => setMark(true), u: () => setMark(false), a: acceptProposals, z: undo, s: save };

function onKey(event) {
  if (event.ctrlKey || event.metaKey || event.altKey || !state.episodes.length) return;
  const key = event.key.length === 1 ? event.key.toLowerCase() : event.key;
  const action = KEYS[key] || EDIT_KEYS[key];
  if (!action) return;
  event.preventDefault();
  if (state.saving && EDIT_KEYS[key]) say("saving… (edits wait until it is done)");
  else action(event);
}

async function loadProposals() {
  try {
    const body = await api("/api/proposals");
    state.proposals = toSets(body.proposals);
    const total = [...state.proposals.values()].reduce((n, frames) => n + frames.size, 0);
    state.proposalNote = body.error || `${total} proposals in the dataset (a: accept)`;
  } catch (error) {
    state.proposalNote = `proposals failed: ${error.message}`;
  }
  if (state.episodes.length) show();
}

async function start() {
  try {
    const info = await api("/api/episodes");
    if (!info.episodes.length) throw new Error("the dataset has no episodes");
    state.episodes = info.episodes;
    state.token = info.token;
    state.saved = new Map(info.episodes.map((e) => [e.index, new Set(e.marks)]));
    state.marks = copySets(state.saved);
    $("dataset").textContent = `${info.repo_id} · ${info.root}`;
    // A state-only dataset has no recorded images: the server renders its `sim_state`.
    const origin = info.rendered ? "  (rendered from sim_state: no cameras were recorded)" : "";
    $("cameras").textContent = info.cameras.join("  |  ") + origin;
    const wanted = Number(new URLSearchParams(location.search).get("episode") || 0);
    state.pos = Math.max(0, state.episodes.findIndex((e) => e.index === wanted));
    say("ready");
    show();
  } catch (error) {
    say(`could not load the dataset: ${error.message}`, true);
    return;
  }
  document.addEventListener("keydown", onKey);
  $("timeline").addEventListener("click", (event) => {
    const box = event.currentTarget.getBoundingClientRect();
    seek(Math.floor(((event.clientX - box.left) / box.width) * current().length));
  });
  $("frame").addEventListener("error", () => say(`frame ${state.frame} could not be loaded`, true));
  window.addEventListener("beforeunload", (event) => {
    if (isDirty()) event.preventDefault(); // the browser asks before discarding unsaved marks
  });
  loadProposals();
}

start();
