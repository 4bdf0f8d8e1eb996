// juicer teleop's live view: the newest camera frame, fetched as soon as the simulation makes it.
// With --teleop.type=browser the keys held on this page drive the arm (sent on every change).
"use strict";

const $ = (id) => document.getElementById(id);
const held = new Set();
let browserKeys = false;

function say(text, isError = false) {
  $("message").textContent = text;
  $("message").classList.toggle("error", isError);
}

// event.key → the key map's names (pynput's: "w", "space", "up", "enter"…).
const SPECIAL_KEYS = {
  " ": "space",
  ArrowUp: "up",
  ArrowDown: "down",
  ArrowLeft: "left",
  ArrowRight: "right",
  Enter: "enter",
  Backspace: "backspace",
};

function keyName(event) {
  return SPECIAL_KEYS[event.key] || event.key.toLowerCase();
}

async function sendKeys() {
  try {
    const response = await fetch("/api/keys", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ held: [...held] }),
    });
    if (!response.ok) say((await response.json()).error || response.statusText, true);
  } catch (error) {
    say(`keys not sent: ${error.message}`, true);
  }
}

function onKey(event, down) {
  if (!browserKeys || event.ctrlKey || event.metaKey || event.altKey) return;
  const key = keyName(event);
  event.preventDefault(); // space and arrows would scroll the page
  if (down === held.has(key)) return; // auto-repeat: nothing changed
  if (down) held.add(key);
  else held.delete(key);
  sendKeys();
}

async function loadInfo() {
  const info = await (await fetch("/api/info")).json();
  browserKeys = info.browser_keys;
  $("cameras").textContent = info.cameras.join(" | ");
  $("keys").textContent = info.keys;
  $("keys-note").textContent = browserKeys
    ? "Keys typed on this page drive the arm."
    : "Keys go to the teleop device (keyboard, gamepad or leader arm), not to this page.";
}

function showFrame(response, blob) {
  const status = $("status");
  const seq = response.headers.get("X-Frame-Seq");
  const episode = response.headers.get("X-Episode");
  const time = response.headers.get("X-Sim-Time");
  const previous = $("frame").src;
  $("frame").src = URL.createObjectURL(blob);
  if (previous) URL.revokeObjectURL(previous);
  status.dataset.seq = seq;
  status.dataset.episode = episode ?? "";
  $("position").textContent = `${episode === null ? "" : `episode ${episode}  `}t = ${time} s`;
}

async function poll() {
  for (;;) {
    let response;
    try {
      response = await fetch(`/api/frame?after=${$("status").dataset.seq}`, { cache: "no-store" });
    } catch (error) {
      say("the teleop session is not answering", true);
      await new Promise((resolve) => setTimeout(resolve, 1000));
      continue;
    }
    if (response.status === 200) {
      showFrame(response, await response.blob());
      say("");
    } else if (response.status === 410) {
      say("teleoperation has ended");
      $("status").dataset.ended = "true";
      return;
    } else if (response.status !== 204) {
      say(`frame request failed: ${response.status} ${response.statusText}`, true);
      await new Promise((resolve) => setTimeout(resolve, 1000));
    }
  }
}

document.addEventListener("keydown", (event) => onKey(event, true));
document.addEventListener("keyup", (event) => onKey(event, false));
window.addEventListener("blur", () => {
  if (browserKeys && held.size) {
    held.clear(); // keys released while the page had no focus never send their key-up
    sendKeys();
  }
});

loadInfo()
  .catch((error) => say(`cannot load the session: ${error.message}`, true))
  .finally(poll);
