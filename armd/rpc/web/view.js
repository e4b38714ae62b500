// The 3-D view: forward kinematics of the config's chain and a small perspective renderer on a 2-D canvas.
// No library: the arm is a chain of capsules and frames, which lines with round caps draw well enough,
// and the page must work offline. World frame: the arm's base frame, z up, x forward (metres).

// -- kinematics: the same composition as the daemon, T_tool = T_base · Π (C_i · M_i(q_i)) · T_tool_origin

function rpyMatrix([r, p, y]) {
  const cr = Math.cos(r), sr = Math.sin(r), cp = Math.cos(p), sp = Math.sin(p), cy = Math.cos(y), sy = Math.sin(y);
  return [
    [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
    [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
    [-sp, cp * sr, cp * cr],
  ];
}

function matMul(a, b) {
  return a.map((row) => [0, 1, 2].map((j) => row[0] * b[0][j] + row[1] * b[1][j] + row[2] * b[2][j]));
}

function matVec(a, v) {
  return a.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);
}

function add(a, b) {
  return [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
}

function sub(a, b) {
  return [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
}

function scale(a, s) {
  return [a[0] * s, a[1] * s, a[2] * s];
}

function dot(a, b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

function unit(a) {
  return scale(a, 1 / Math.hypot(a[0], a[1], a[2]));
}

// Rotation by angle about a unit axis (Rodrigues: I + sin K + (1 − cos) K²).
function axisAngle(axis, angle) {
  const [x, y, z] = axis;
  const k = [[0, -z, y], [z, 0, -x], [-y, x, 0]];
  const k2 = matMul(k, k);
  const s = Math.sin(angle), c = 1 - Math.cos(angle);
  return [0, 1, 2].map((i) => [0, 1, 2].map((j) => (i === j ? 1 : 0) + s * k[i][j] + c * k2[i][j]));
}

// Every frame of the chain at joint angles q: [{R, p}] for the base, each joint (after its motion), the tool.
export function chainFrames(config, q) {
  let R = rpyMatrix(config.base_origin.rpy);
  let p = [...config.base_origin.xyz];
  const frames = [{ R, p }];
  config.joints.forEach((joint, i) => {
    const axis = unit(joint.axis);
    const Rc = rpyMatrix(joint.origin.rpy);
    let offset = joint.origin.xyz;
    let local = Rc;
    if (joint.type === "revolute") local = matMul(Rc, axisAngle(axis, q[i]));
    else offset = add(offset, scale(matVec(Rc, axis), q[i]));
    p = add(p, matVec(R, offset));
    R = matMul(R, local);
    frames.push({ R, p });
  });
  const toolR = rpyMatrix(config.tool.origin.rpy);
  frames.push({ R: matMul(R, toolR), p: add(p, matVec(R, config.tool.origin.xyz)) });
  return frames;
}

// -- the camera: orbit about a target, pan in the view plane, zoom by distance

export class Camera {
  constructor() {
    this.target = [0, 0, 0.15];
    this.yaw = -0.9;
    this.pitch = 0.45;
    this.distance = 1.2;
    this.fov = 0.8;
  }

  basis() {
    const cp = Math.cos(this.pitch);
    const eye = add(this.target, scale([cp * Math.cos(this.yaw), cp * Math.sin(this.yaw), Math.sin(this.pitch)], this.distance));
    const forward = unit(sub(this.target, eye));
    const right = unit(cross(forward, [0, 0, 1]));
    return { eye, forward, right, up: cross(right, forward) };
  }

  orbit(dx, dy) {
    this.yaw -= dx * 0.01;
    this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch + dy * 0.01));
  }

  pan(dx, dy, height) {
    const { right, up } = this.basis();
    const metresPerPixel = (2 * this.distance * Math.tan(this.fov / 2)) / height;
    this.target = add(this.target, add(scale(right, -dx * metresPerPixel), scale(up, dy * metresPerPixel)));
  }

  zoom(steps) {
    this.distance = Math.max(0.1, Math.min(20, this.distance * Math.exp(steps * 0.001)));
  }
}

// -- drawing

const IDENTITY = { R: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], p: [0, 0, 0] };

// Each collision body's frame: the base is the base frame itself, a joint's link moves with it, the tool with the tool.
function bodyFrames(config, frames) {
  const bodies = { [config.base]: IDENTITY, [config.tool.name]: frames[frames.length - 1] };
  config.joints.forEach((joint, i) => (bodies[joint.name] = frames[i + 1]));
  return bodies;
}

function place(frame, point) {
  return add(frame.p, matVec(frame.R, point));
}

const COLOURS = { x: "#d33", y: "#2a2", z: "#36d", arm: "#4a5866", joint: "#f2a93b", preview: "rgba(240,140,30,0.45)",
  shape: "rgba(60,130,200,0.25)", obstacle: "rgba(200,40,40,0.35)", runTime: "rgba(230,120,0,0.85)" };

// A shape as the socket writes it (the config's keep-out schema: type, center, size, rpy, from, to, radius)
// in the form the config method gives (kind, origin, start, end), which drawShape draws.
export function shapeOf(entry) {
  if (entry.type === "box") return { kind: "box", size: entry.size, origin: { xyz: entry.center || [0, 0, 0], rpy: entry.rpy || [0, 0, 0] } };
  if (entry.type === "sphere") return { kind: "sphere", center: entry.center, radius: entry.radius };
  return { kind: "capsule", start: entry.from, end: entry.to, radius: entry.radius };
}

export class View {
  constructor(canvas, config) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.config = config;
    this.camera = new Camera();
    this.q = null; // measured joint angles being drawn
    this.previewQ = null; // slider pose, drawn as a ghost
    this.goal = null; // tool position of the goal pose
    this.target = null; // the last IK target sent from this page
    this.obstacles = []; // the run-time obstacles (the `obstacles` method's), drawn in their own colour
    this.obstaclesDrawn = []; // their names, as last drawn (for the tests)
    this.drawnQ = null;
    this.drawnTool = null;
    this.frames = 0;
    this.dirty = true;
    this.linkRadius = 0.018;
    this.listen();
    const loop = () => {
      if (this.dirty) this.draw();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  set(fields) {
    Object.assign(this, fields);
    this.dirty = true;
  }

  listen() {
    let last = null;
    this.canvas.addEventListener("contextmenu", (event) => event.preventDefault());
    this.canvas.addEventListener("pointerdown", (event) => {
      last = { x: event.clientX, y: event.clientY, pan: event.button !== 0 || event.shiftKey };
      this.canvas.setPointerCapture(event.pointerId);
    });
    this.canvas.addEventListener("pointermove", (event) => {
      if (!last) return;
      const dx = event.clientX - last.x, dy = event.clientY - last.y;
      if (last.pan) this.camera.pan(dx, dy, this.canvas.clientHeight);
      else this.camera.orbit(dx, dy);
      last.x = event.clientX;
      last.y = event.clientY;
      this.dirty = true;
    });
    this.canvas.addEventListener("pointerup", () => (last = null));
    this.canvas.addEventListener("wheel", (event) => {
      event.preventDefault();
      this.camera.zoom(event.deltaY);
      this.dirty = true;
    }, { passive: false });
  }

  // Screen point and depth of a world point, or null behind the camera.
  project(point, basis, focal, width, height) {
    const d = sub(point, basis.eye);
    const depth = dot(d, basis.forward);
    if (depth < 0.01) return null;
    return { x: width / 2 + (focal * dot(d, basis.right)) / depth, y: height / 2 - (focal * dot(d, basis.up)) / depth, depth };
  }

  draw() {
    this.dirty = false;
    const canvas = this.canvas;
    const ratio = window.devicePixelRatio || 1;
    const width = canvas.clientWidth, height = canvas.clientHeight;
    if (canvas.width !== Math.round(width * ratio) || canvas.height !== Math.round(height * ratio)) {
      canvas.width = Math.round(width * ratio);
      canvas.height = Math.round(height * ratio);
    }
    const ctx = this.ctx;
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.clearRect(0, 0, width, height);
    const basis = this.camera.basis();
    const focal = height / (2 * Math.tan(this.camera.fov / 2));
    const at = (point) => this.project(point, basis, focal, width, height);
    const line = (a, b, colour, lineWidth = 1, dash = []) => {
      const pa = at(a), pb = at(b);
      if (!pa || !pb) return;
      ctx.strokeStyle = colour;
      ctx.lineWidth = lineWidth;
      ctx.setLineDash(dash);
      ctx.beginPath();
      ctx.moveTo(pa.x, pa.y);
      ctx.lineTo(pb.x, pb.y);
      ctx.stroke();
      ctx.setLineDash([]);
    };
    const dotAt = (point, radius, colour) => {
      const p = at(point);
      if (!p) return;
      ctx.fillStyle = colour;
      ctx.beginPath();
      ctx.arc(p.x, p.y, Math.max(2, (focal * radius) / p.depth), 0, 2 * Math.PI);
      ctx.fill();
    };
    this.drawFloor(line);
    this.drawAxes(line, { R: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], p: [0, 0, 0] }, 0.1, 2);
    if (this.previewQ) this.drawArm(at, line, dotAt, this.previewQ, COLOURS.preview, COLOURS.preview, focal);
    this.shapesDrawn = 0;
    const workspace = this.config.workspace || { keep_out: [] };
    workspace.keep_out.forEach((obstacle) => this.drawShape(at, line, dotAt, IDENTITY, obstacle.shape, COLOURS.obstacle, focal));
    const drawnBefore = this.shapesDrawn; // the run-time obstacles are counted apart from the config's shapes
    this.obstacles.forEach((entry) => this.drawShape(at, line, dotAt, IDENTITY, shapeOf(entry), COLOURS.runTime, focal, 2.5));
    this.shapesDrawn = drawnBefore;
    this.obstaclesDrawn = this.obstacles.map((entry) => entry.name);
    if (this.q) {
      const frames = this.drawArm(at, line, dotAt, this.q, COLOURS.arm, COLOURS.joint, focal);
      const bodies = bodyFrames(this.config, frames);
      const shapes = (this.config.collision && this.config.collision.shapes) || {};
      Object.entries(shapes).forEach(([body, list]) => {
        if (bodies[body]) list.forEach((shape) => this.drawShape(at, line, dotAt, bodies[body], shape, COLOURS.shape, focal));
      });
      this.drawAxes(line, frames[frames.length - 1], 0.05, 2);
      this.drawnQ = [...this.q];
      this.drawnTool = [...frames[frames.length - 1].p];
    }
    if (this.goal) this.drawMarker(at, ctx, this.goal, "#1a9c4a", "goal");
    if (this.target) this.drawMarker(at, ctx, this.target, "#b0309b", "IK target");
    this.frames += 1;
  }

  // One collision shape (capsule, sphere, box) given in a body's frame.
  drawShape(at, line, dotAt, frame, shape, colour, focal, edgeWidth = 1.5) {
    this.shapesDrawn += 1;
    if (shape.kind === "capsule") {
      const a = place(frame, shape.start), b = place(frame, shape.end);
      const middle = at(scale(add(a, b), 0.5));
      this.ctx.lineCap = "round";
      line(a, b, colour, middle ? Math.max(2, (2 * focal * shape.radius) / middle.depth) : 2);
      this.ctx.lineCap = "butt";
    } else if (shape.kind === "sphere") {
      dotAt(place(frame, shape.center), shape.radius, colour);
    } else if (shape.kind === "box") {
      const turn = matMul(frame.R, rpyMatrix(shape.origin.rpy));
      const centre = place(frame, shape.origin.xyz);
      const corner = (i) => add(centre, matVec(turn, shape.size.map((edge, k) => ((i >> k) & 1 ? 0.5 : -0.5) * edge)));
      for (let i = 0; i < 8; i++) {
        for (let k = 0; k < 3; k++) if (!((i >> k) & 1)) line(corner(i), corner(i | (1 << k)), colour, edgeWidth);
      }
    }
  }

  drawFloor(line) {
    const half = 0.5, step = 0.05;
    for (let v = -half; v <= half + 1e-9; v += step) {
      const colour = Math.abs(v) < 1e-9 ? "#9aa4ad" : "#dde2e6";
      line([v, -half, 0], [v, half, 0], colour);
      line([-half, v, 0], [half, v, 0], colour);
    }
  }

  drawAxes(line, frame, length, width) {
    ["x", "y", "z"].forEach((name, i) => {
      const tip = add(frame.p, scale([frame.R[0][i], frame.R[1][i], frame.R[2][i]], length));
      line(frame.p, tip, COLOURS[name], width);
    });
  }

  // The chain as capsules from frame origin to frame origin, its joints as discs; returns the frames.
  drawArm(at, line, dotAt, q, colour, jointColour, focal) {
    const frames = chainFrames(this.config, q);
    for (let i = 1; i < frames.length; i++) {
      const a = frames[i - 1].p, b = frames[i].p;
      const middle = at(scale(add(a, b), 0.5));
      const width = middle ? Math.max(2, (2 * focal * this.linkRadius) / middle.depth) : 2;
      this.ctx.lineCap = "round";
      line(a, b, colour, width);
      this.ctx.lineCap = "butt";
    }
    frames.slice(1, -1).forEach((frame) => dotAt(frame.p, this.linkRadius * 0.8, jointColour));
    return frames;
  }

  drawMarker(at, ctx, point, colour, label) {
    const p = at(point);
    if (!p) return;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(p.x, p.y, 7, 0, 2 * Math.PI);
    ctx.moveTo(p.x - 10, p.y);
    ctx.lineTo(p.x + 10, p.y);
    ctx.moveTo(p.x, p.y - 10);
    ctx.lineTo(p.x, p.y + 10);
    ctx.stroke();
    ctx.fillStyle = colour;
    ctx.font = "12px sans-serif";
    ctx.fillText(label, p.x + 10, p.y - 8);
  }
}
