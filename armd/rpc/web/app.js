// The page: a JSON-RPC client of /rpc (the socket API, unchanged) and the controls around the 3-D view.
import { View, chainFrames } from "/view.js";

const STATE_RATE_HZ = 30; // state notifications drive the view and the panels
const ESTOP_HOLD_MS = 1000; // holding STOP this long makes it an emergency stop
const RECONNECT_MS = 1000;
const HISTORY_S = 60; // servo plots cover the last minute
const HISTORY_STEP_S = 0.5;

const $ = (id) => document.getElementById(id);

// Token for a non-loopback service: from the address (#token=...), kept for this tab only.
function pageToken() {
  const match = location.hash.match(/token=([^&]+)/);
  if (match) {
    sessionStorage.setItem("armd-token", decodeURIComponent(match[1]));
    history.replaceState(null, "", location.pathname);
  }
  return sessionStorage.getItem("armd-token");
}

class Rpc {
  constructor(onNotify, onStatus) {
    this.onNotify = onNotify;
    this.onStatus = onStatus;
    this.nextId = 1;
    this.pending = new Map();
    this.connect();
  }

  connect() {
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    this.socket = new WebSocket(`${scheme}//${location.host}/rpc`);
    this.socket.onopen = async () => {
      const token = pageToken();
      try {
        if (token) await this.call("authenticate", { token });
        this.onStatus(true);
      } catch (error) {
        this.onStatus(false, error.message);
      }
    };
    this.socket.onmessage = (event) => this.receive(JSON.parse(event.data));
    this.socket.onclose = (event) => {
      for (const { reject } of this.pending.values()) reject(new Error("connection closed"));
      this.pending.clear();
      this.onStatus(false, event.reason || "disconnected");
      setTimeout(() => this.connect(), RECONNECT_MS);
    };
  }

  receive(message) {
    for (const item of Array.isArray(message) ? message : [message]) {
      if (item.method) {
        this.onNotify(item.method, item.params);
        continue;
      }
      const waiter = this.pending.get(item.id);
      if (!waiter) continue;
      this.pending.delete(item.id);
      if (item.error) {
        const error = new Error(item.error.message);
        error.code = item.error.code;
        error.data = item.error.data;
        waiter.reject(error);
      } else waiter.resolve(item.result);
    }
  }

  call(method, params) {
    const id = this.nextId++;
    const request = { jsonrpc: "2.0", id, method };
    if (params !== undefined) request.params = params;
    return new Promise((resolve, reject) => {
      if (this.socket.readyState !== WebSocket.OPEN) {
        reject(new Error("not connected"));
        return;
      }
      this.pending.set(id, { resolve, reject });
      this.socket.send(JSON.stringify(request));
    });
  }
}

const app = { config: null, state: null, view: null, rpc: null, ready: false, history: new Map(), lastSample: 0, states: 0 };
window.armd = app;
app.showState = (state) => showState(state); // for the tests: a state the simulator would rarely send

function say(text, error = false) {
  const message = $("message");
  message.textContent = text;
  message.className = error ? "error" : "";
}

// Run a call from a control; its outcome goes to the status line.
async function act(what, method, params) {
  try {
    say(`${what}…`);
    const result = await app.rpc.call(method, params);
    say(`${what}: done`);
    return result;
  } catch (error) {
    say(`${what}: ${error.message}`, true);
    return null;
  }
}

function fixed(value, digits = 3) {
  return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
}

function onStatus(connected, reason) {
  const badge = $("connection");
  badge.textContent = connected ? "connected" : `offline: ${reason}`;
  badge.className = `badge ${connected ? "ok" : "bad"}`;
  if (connected) start();
}

async function start() {
  app.config = await app.rpc.call("config");
  if (!app.view) {
    app.view = new View($("view"), app.config);
    buildControls(app.config);
  }
  await fetchObstacles();
  await app.rpc.call("subscribe", { rate_hz: STATE_RATE_HZ });
  app.ready = true;
}

// The run-time obstacles: fetched on load, and again whenever a state's obstacles_version says they changed.
async function fetchObstacles() {
  if (app.fetchingObstacles) return;
  app.fetchingObstacles = true;
  try {
    const listed = await app.rpc.call("obstacles");
    app.obstaclesVersion = listed.version;
    app.view.set({ obstacles: listed.obstacles });
  } catch (error) {
    say(`obstacles: ${error.message}`, true);
  } finally {
    app.fetchingObstacles = false;
  }
}

function onNotify(method, params) {
  if (method !== "state") return;
  app.state = params;
  app.states += 1;
  showState(params);
  if (params.obstacles_version !== app.obstaclesVersion) fetchObstacles();
}

function showState(state) {
  const badge = $("arm-state");
  badge.textContent = state.state;
  badge.className = `badge ${state.state === "fault" ? "bad" : "ok"}`;
  $("loop").textContent = `loop ${fixed(state.loop_hz, 1)} Hz, jitter ${fixed(state.loop_jitter_ms, 2)} ms`;
  const known = allKnown(state.q);
  $("tool").textContent = state.tool_position
    ? `tool ${state.tool_position.map((v) => fixed(v)).join(" ")} m`
    : "tool unknown (a joint's position was not read)";
  if (app.view) {
    const goal = allKnown(state.q_goal) ? toolOf(state.q_goal) : null;
    // A pose with an unread joint is not drawn: the view keeps the last known one.
    app.view.set(known ? { q: state.q, goal } : { goal });
  }
  $("torque-state").textContent = state.torque ? "on" : "off";
  if ("gripper_width" in state) $("gripper-state").textContent = `${fixed(state.gripper_width)} m`;
  showFaults(state.faults);
  showServos(state.servos);
  if (known && !app.previewing) syncSliders(state.q);
}

function allKnown(values) {
  return Array.isArray(values) && values.every((v) => typeof v === "number");
}

function toolOf(q) {
  const frames = chainFrames(app.config, q);
  return frames[frames.length - 1].p;
}

function showFaults(faults) {
  const list = $("faults");
  $("faults-panel").classList.toggle("latched", faults.length > 0);
  list.replaceChildren(
    ...(faults.length
      ? faults.map((fault) => {
          const item = document.createElement("li");
          item.className = "fault";
          const where = fault.joint === null ? "" : `${fault.joint} (servo ${fault.servo_id}): `;
          item.textContent = `${where}${fault.reason}: ${fault.message}`;
          return item;
        })
      : [Object.assign(document.createElement("li"), { className: "none", textContent: "none" })]),
  );
}

function showServos(servos) {
  const now = performance.now() / 1000;
  const sample = now - app.lastSample >= HISTORY_STEP_S;
  if (sample) app.lastSample = now;
  const body = $("servos").tBodies[0];
  servos.forEach((servo, i) => {
    const history = app.history.get(servo.id) || [];
    if (sample) {
      history.push([servo.temperature, servo.voltage]);
      if (history.length > HISTORY_S / HISTORY_STEP_S) history.shift();
      app.history.set(servo.id, history);
    }
    let row = body.rows[i];
    if (!row) {
      row = body.insertRow();
      for (let c = 0; c < 6; c++) row.insertCell();
      const plot = document.createElement("canvas");
      plot.width = 120;
      plot.height = 24;
      row.insertCell().append(plot);
    }
    const values = [servo.id, fixed(servo.temperature, 0), fixed(servo.voltage, 1), fixed(servo.current, 0), fixed(servo.load, 0), servo.hardware_error || "–"];
    values.forEach((value, c) => (row.cells[c].textContent = value));
    if (sample) plot(row.cells[6].firstChild, history);
  });
}

// Temperature (red) and voltage (blue) over the last minute, each scaled to its own range.
function plot(canvas, history) {
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  [["#c33", 0], ["#36c", 1]].forEach(([colour, k]) => {
    const values = history.map((h) => h[k]).filter((v) => v !== null && v !== undefined);
    if (values.length < 2) return;
    const low = Math.min(...values), high = Math.max(...values), span = high - low || 1;
    ctx.strokeStyle = colour;
    ctx.beginPath();
    values.forEach((v, i) => {
      const x = (i / (HISTORY_S / HISTORY_STEP_S)) * canvas.width;
      const y = canvas.height - 2 - ((v - low) / span) * (canvas.height - 4);
      if (i === 0) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    });
    ctx.stroke();
  });
}

// -- controls

function buildControls(config) {
  $("arm-name").textContent = config.name;
  document.title = `armd: ${config.name}`;
  const joints = $("joints");
  config.joints.forEach((joint, i) => {
    const row = document.createElement("label");
    row.className = "joint";
    const slider = Object.assign(document.createElement("input"), {
      type: "range", min: joint.limits.lower, max: joint.limits.upper, step: "any", id: `joint-${i}`,
    });
    const value = document.createElement("span");
    row.append(joint.name, slider, value);
    slider.addEventListener("input", () => {
      app.previewing = true;
      app.view.set({ previewQ: sliderPose() });
      showSliderValues();
    });
    joints.append(row);
  });
  $("joints-move").onclick = async () => {
    const q = sliderPose();
    await act("move joints", "move_joints", { q });
    app.previewing = false;
    app.view.set({ previewQ: null });
  };
  $("joints-reset").onclick = () => {
    app.previewing = false;
    app.view.set({ previewQ: null });
  };
  setupPoses();
  if (config.gripper) {
    $("gripper-panel").hidden = false;
    $("gripper-open").onclick = () => act("gripper open", "gripper", { action: "open" });
    $("gripper-close").onclick = () => act("gripper close", "gripper", { action: "close" });
    $("gripper-set").onclick = () => act("gripper width", "gripper", { width: Number($("gripper-width").value) });
  }
}

function sliderPose() {
  return app.config.joints.map((_, i) => Number($(`joint-${i}`).value));
}

function syncSliders(q) {
  q.forEach((angle, i) => {
    const slider = $(`joint-${i}`);
    if (slider) slider.value = angle;
  });
  showSliderValues();
}

function showSliderValues() {
  document.querySelectorAll(".joint").forEach((row) => {
    row.lastChild.textContent = `${fixed(Number(row.querySelector("input").value))} rad`;
  });
}

// Named poses: the service's pose book (the config's poses and those saved since, by `set_pose`),
// gone to with `home`. Saving names the measured pose in the service; `armd pose save NAME` also
// writes it into the config file, which the page cannot reach.
function setupPoses() {
  const fill = async () => {
    const listed = await act("list poses", "poses", {});
    if (!listed) return;
    const options = [["", "rest"], ...Object.keys(listed.poses).map((name) => [name, name])];
    $("poses").replaceChildren(...options.map(([value, text]) => Object.assign(document.createElement("option"), { value, textContent: text })));
  };
  fill();
  $("pose-go").onclick = () => {
    const name = $("poses").value;
    act(`go to ${name || "rest"}`, "home", name ? { pose: name } : {});
  };
  $("pose-save").onclick = async () => {
    const name = $("pose-name").value.trim();
    if (!name) return say("save: give the pose a name", true);
    if (await act(`save ${name}`, "set_pose", { name })) await fill();
  };
}

function setupStop() {
  const button = $("stop");
  let timer = null;
  // Stop on press, at once; held long enough it becomes an emergency stop.
  button.addEventListener("pointerdown", () => {
    app.rpc.call("stop", {}).then(() => say("stopped"), (error) => say(`stop: ${error.message}`, true));
    timer = setTimeout(() => {
      timer = null;
      act("emergency stop", "stop", { estop: true });
    }, ESTOP_HOLD_MS);
  });
  const release = () => {
    if (timer) clearTimeout(timer);
    timer = null;
  };
  button.addEventListener("pointerup", release);
  button.addEventListener("pointerleave", release);
  document.addEventListener("keydown", (event) => {
    if (event.key === "Escape") app.rpc.call("stop", {}).then(() => say("stopped"), () => {});
  });
}

function setupForms() {
  $("reach-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const form = event.target.elements;
    const params = { position: ["x", "y", "z"].map((k) => Number(form[k].value)), linear: form.linear.checked };
    const rpy = ["roll", "pitch", "yaw"].map((k) => form[k].value);
    if (rpy.some((v) => v !== "")) params.rpy = rpy.map(Number);
    else if (form.point_down.checked) params.axis = [0, 0, -1];
    if (form.speed.value) params.speed = Number(form.speed.value);
    app.view.set({ target: params.position });
    act("reach", "reach", params);
  });
  document.querySelectorAll("#jog button").forEach((button) => {
    button.onclick = () => {
      if (!app.state || !app.state.tool_position) return say("jog: the tool position is not known", true);
      const position = [...app.state.tool_position];
      position[Number(button.dataset.axis)] += Number(button.dataset.sign) * Number($("jog-step").value);
      app.view.set({ target: position });
      act(`jog ${button.textContent}`, "reach", { position, linear: true });
    };
  });
  $("torque-on").onclick = () => act("torque on", "torque", { enable: true });
  $("torque-off").onclick = () => {
    if (confirm("Torque off: the arm drops (Dynamixels have no brakes). Continue?")) act("torque off", "torque", { enable: false });
  };
  $("clear-faults").onclick = () => act("clear faults", "clear_faults");
}

app.rpc = new Rpc(onNotify, onStatus);
setupStop();
setupForms();
