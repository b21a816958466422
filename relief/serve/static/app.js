// The relief-serve page: upload photos, follow their jobs, show mask, relief and mesh in 3D.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const jobs = [];          // {id, name}
let current = null;       // the job shown
let defaults = null;

// ---- 3D view -------------------------------------------------------------------------
// preserveDrawingBuffer: the canvas can be read back (the browser test checks it is drawn).
const renderer = new THREE.WebGLRenderer({ canvas: $("viewer"), antialias: true, preserveDrawingBuffer: true });
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x111111);
const camera = new THREE.PerspectiveCamera(35, 1, 0.1, 10000);
const controls = new OrbitControls(camera, renderer.domElement);
scene.add(new THREE.AmbientLight(0xffffff, 0.35));
const sun = new THREE.DirectionalLight(0xffffff, 2.2);
scene.add(sun);
let mesh = null;

function placeLight() {
  // Azimuth clockwise from the picture's top, as --light-azimuth; 40 degrees above the plate.
  const azimuth = THREE.MathUtils.degToRad(Number($("light").value));
  const radius = 1000, elevation = THREE.MathUtils.degToRad(40);
  const target = mesh ? mesh.geometry.boundingBox.getCenter(new THREE.Vector3()) : new THREE.Vector3();
  sun.position.set(target.x + radius * Math.cos(elevation) * Math.sin(azimuth),
                   target.y + radius * Math.cos(elevation) * Math.cos(azimuth),
                   target.z + radius * Math.sin(elevation));
  sun.target.position.copy(target);
  sun.target.updateMatrixWorld();
}

function resize() {
  const canvas = renderer.domElement;
  const width = canvas.clientWidth, height = canvas.clientHeight;
  if (canvas.width !== width || canvas.height !== height) {
    renderer.setSize(width, height, false);
    camera.aspect = width / Math.max(height, 1);
    camera.updateProjectionMatrix();
  }
}

// Drawn on demand (a moved camera or light, a new mesh, a resized window), not every frame:
// a page left open costs no CPU, and the relief worker beside it keeps the machine's cores.
let drawQueued = false;
function draw() {
  if (drawQueued) return;
  drawQueued = true;
  requestAnimationFrame(() => {
    drawQueued = false;
    resize();
    renderer.render(scene, camera);
  });
}
controls.addEventListener("change", draw);
window.addEventListener("resize", draw);
$("light").addEventListener("input", () => { placeLight(); draw(); });

async function showMesh(url) {
  // The job's GLB: binary glTF with normals, in metres as glTF says; shown in millimetres.
  const data = await (await fetch(url)).arrayBuffer();
  const gltf = await new GLTFLoader().parseAsync(data, "");
  let geometry = null;
  gltf.scene.traverse((node) => { if (node.isMesh && !geometry) geometry = node.geometry; });
  geometry.scale(1000, 1000, 1000);
  geometry.computeBoundingBox();
  if (mesh) { scene.remove(mesh); mesh.geometry.dispose(); }
  mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({ color: 0xd8d0c0, roughness: 0.75, metalness: 0.0 }));
  scene.add(mesh);
  const box = geometry.boundingBox, centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3());
  controls.target.copy(centre);
  camera.up.set(0, 1, 0);
  camera.position.set(centre.x, centre.y - 0.35 * size.y, centre.z + 1.6 * Math.max(size.x, size.y));
  camera.lookAt(centre);
  controls.update();
  placeLight();
  draw();
  document.body.dataset.meshTriangles = String((geometry.index ? geometry.index.count : geometry.attributes.position.count) / 3);
}

// ---- settings ------------------------------------------------------------------------
// The form is built from the server's description of its settings (/api/defaults): one
// control per setting, with its default, limits, unit and help; nothing is written twice.
async function loadDefaults() {
  defaults = await (await fetch("/api/defaults")).json();
  const fields = defaults.settings.map((setting) => {
    const label = document.createElement("label");
    let control;
    if (setting.kind === "choice") {
      control = document.createElement("select");
      for (const choice of setting.choices) control.add(new Option(choice, choice));
      control.value = setting.default;
    } else {
      control = document.createElement("input");
      control.type = "number";
      control.step = setting.kind === "int" ? "1" : "any";
      if (setting.low !== null && !setting.zero_is_none) control.min = setting.low;
      if (setting.high !== null) control.max = setting.high;
      control.value = setting.default ?? "";
      if (setting.optional) control.placeholder = "not set";
    }
    control.id = setting.name;
    control.dataset.setting = setting.kind;
    label.title = [setting.help, setting.limits].filter(Boolean).join(" ");
    label.append(`${setting.title} `, control, setting.unit && setting.unit !== "degrees" ? ` ${setting.unit}` : "");
    return label;
  });
  $("setting-fields").replaceChildren(...fields);
  const light = defaults.settings.find((s) => s.name === "light_azimuth_deg");
  if (light) $("light").value = light.default;
  fromAddress();
  $("setting-fields").addEventListener("change", toAddress);
}

// ---- the settings in the page's address ----------------------------------------------
// Every setting that differs from its default is in the address (?shape=oval&frame_mm=5),
// so that a link or a bookmark opens the page with the same settings.
function toAddress() {
  const params = new URLSearchParams();
  for (const setting of defaults.settings) {
    const control = $(setting.name);
    if (control && control.value !== String(setting.default ?? "")) params.set(setting.name, control.value);
  }
  const query = params.toString();
  history.replaceState(null, "", query ? `?${query}` : location.pathname);
}

function fromAddress() {
  const params = new URLSearchParams(location.search);
  for (const setting of defaults.settings) {
    const control = $(setting.name);
    if (!control || !params.has(setting.name)) continue;
    const value = params.get(setting.name);
    // A choice the server does not offer is left at its default (a link from another version).
    if (control.tagName === "SELECT" && ![...control.options].some((o) => o.value === value)) continue;
    control.value = value;
  }
}

// The current value of every setting in the form, as text (the server checks them).
function formSettings() {
  const values = {};
  for (const control of $("setting-fields").querySelectorAll("[data-setting]")) values[control.id] = control.value;
  return values;
}

// ---- jobs ----------------------------------------------------------------------------
async function upload(file, persons, mask) {
  const form = new FormData();
  form.append("photo", file);
  if (mask) form.append("mask", mask);
  if (persons) form.append("persons", persons);
  for (const [key, value] of Object.entries(formSettings())) form.append(key, value);
  const response = await fetch("/api/jobs", { method: "POST", body: form });
  const body = await answerOf(response);
  if (!response.ok) { showError(`${file.name}: ${body.error}`); return; }
  jobs.push({ id: body.id, name: mask ? `${file.name} (own mask)` : file.name, file });
  renderQueue();
  if (!current) select(body.id);
}

// The server's JSON answer, or its text as the error of one that is not JSON (a proxy's page).
async function answerOf(response) {
  const text = await response.text();
  try { return JSON.parse(text); } catch { return { error: text.slice(0, 300) || `HTTP ${response.status}` }; }
}

function showError(text) {
  $("result").hidden = false;
  $("message").textContent = text;
}

function renderQueue() {
  $("queue").replaceChildren(...jobs.map((job) => {
    const item = document.createElement("li");
    item.textContent = job.name;
    item.dataset.job = job.id;
    item.className = job.id === current ? "current" : "";
    item.onclick = () => select(job.id);
    return item;
  }));
}

function select(id) {
  current = id;
  renderQueue();
  poll(id);
}

let shownVersion = "";
async function poll(id) {
  if (id !== current) return;
  // wait=5: the server answers as soon as the job has finished (or after 5 s), so the page
  // learns of it at once without asking many times a second.
  const job = await (await fetch(`/api/jobs/${id}?wait=5`)).json();
  $("result").hidden = false;
  const waiting = job.status === "queued" ? `waiting (${job.queue_position} in the queue)` : job.status;
  $("status").textContent = `${jobs.find((j) => j.id === id)?.name ?? ""}: ${waiting}`;
  document.body.dataset.status = job.status;
  $("status").classList.toggle("busy", job.status === "queued" || job.status === "running");
  $("message").textContent = job.status === "failed" ? job.message : "";
  if (job.status === "queued" || job.status === "running") { setTimeout(() => poll(id), 50); return; }
  if (job.status !== "done") return;
  // What the photo job warned of (a mask that looks inverted, a relief lower than asked).
  $("message").textContent = (job.report.warnings ?? []).map((w) => `warning: ${w}`).join("\n");
  const version = JSON.stringify(job.report.export);
  if (version === shownVersion) return;
  shownVersion = version;
  const stamp = `?t=${Date.now()}`;
  $("photo").src = job.files.photo;
  $("instances").src = job.files.instances + stamp;
  $("mask-link").href = job.files.mask;
  $("preview").src = job.files.preview + stamp;
  $("persons").textContent = `${job.report.persons_found} (kept ${job.report.persons_kept.join(", ")})`;
  renderPersons(job);
  $("downloads").replaceChildren(...["stl", "3mf", "obj", "glb", "exr", "png", "json", "zip"].filter((k) => job.files[k]).map((kind) => {
    const link = document.createElement("a");
    link.href = job.files[kind]; link.textContent = kind === "zip" ? "all files (ZIP)" : kind.toUpperCase();
    link.download = "";
    link.id = `download-${kind}`;
    return link;
  }));
  $("reexport").disabled = false;
  await showMesh(job.files.glb + stamp);
  // Two frames later the mesh is on the canvas.
  await new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)));
  document.body.dataset.shown = id;
  performance.mark("shown");
}

function renderPersons(job) {
  const box = $("person-choice");
  const boxes = [];
  for (let k = 1; k <= job.report.persons_found; k++) {
    const label = document.createElement("label");
    const check = document.createElement("input");
    check.type = "checkbox"; check.value = k; check.checked = job.report.persons_kept.includes(k);
    label.append(check, ` person ${k}`);
    boxes.push(label);
  }
  const button = document.createElement("button");
  button.textContent = "Keep only the ticked persons";
  button.onclick = () => {
    const kept = [...box.querySelectorAll("input:checked")].map((c) => c.value).join(",");
    const original = jobs.find((j) => j.id === current);
    if (kept && original) upload(original.file, kept).then(() => select(jobs[jobs.length - 1].id));
  };
  box.replaceChildren(...(job.report.persons_found > 1 ? [...boxes, button] : []));
}

$("mask-file").addEventListener("change", () => {
  const original = jobs.find((j) => j.id === current);
  const mask = $("mask-file").files[0];
  if (original && mask) upload(original.file, null, mask).then(() => select(jobs[jobs.length - 1].id));
  $("mask-file").value = "";
});

$("reexport").onclick = async () => {
  if (!current) return;
  const response = await fetch(`/api/jobs/${current}/export`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(formSettings()) });
  const body = await answerOf(response);
  if (!response.ok) { showError(body.error); return; }
  poll(current);
};

// ---- drag and drop -------------------------------------------------------------------
const drop = $("drop");
drop.addEventListener("dragover", (event) => { event.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (event) => {
  event.preventDefault(); drop.classList.remove("over");
  for (const file of event.dataTransfer.files) upload(file);
});
$("file").addEventListener("change", () => { performance.mark("chosen"); for (const file of $("file").files) upload(file); $("file").value = ""; });

loadDefaults();
