// Doorway tour viewer: one equirect panorama per capture node on an inverted sphere, arrows at the
// doors of outgoing arcs, 360° transition videos between nodes, a floorplan minimap, WebXR.
//
// Frames: tour.json is in world metres, z up. three.js is y up, so a world vector (x, y, z) is
// (x, z, -y) here. With that mapping three's SphereGeometry UVs already follow the project's
// equirect convention (column 0 = longitude -pi, row 0 = zenith, longitude 0 along world +x), so
// the sphere needs no flip or rotation.
import * as THREE from 'three';
import { VRButton } from 'three/addons/webxr/VRButton.js';
import { Minimap } from './minimap.js';

const SPHERE_RADIUS = 50;
const ARROW_DISTANCE = 2.2; // metres ahead of the eye, horizontally
const ARROW_DROP = 1.2; // metres below the eye
const GAZE_DWELL_S = 1.5; // XR: looking at an arrow this long selects it
const CLICK_SLOP_PX = 6; // a pointer that moved less than this between down and up is a click

const statusEl = document.getElementById('status');
const minimapCanvas = document.getElementById('minimap');
const params = new URLSearchParams(location.search);
const tourUrl = params.get('tour') || 'tour.json';

const worldToThree = (v) => new THREE.Vector3(v[0], v[2] ?? 0, -v[1]);

// -- scene ----------------------------------------------------------------------------------------
const renderer = new THREE.WebGLRenderer({ antialias: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.xr.enabled = true;
renderer.xr.setReferenceSpaceType('local'); // origin at the head: the sphere centre is the eye
renderer.domElement.classList.add('scene');
document.body.appendChild(renderer.domElement);

const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(75, window.innerWidth / window.innerHeight, 0.05, 200);
camera.rotation.order = 'YXZ';
camera.layers.enable(1); // desktop and mono fallback show the left-eye sphere

// One sphere per eye, as in three.js's VR video example: XR's left camera sees layer 1, the right
// camera layer 2. Viewed from inside, so BackSide.
const sphereGeometry = new THREE.SphereGeometry(SPHERE_RADIUS, 96, 48);
const leftSphere = new THREE.Mesh(sphereGeometry, new THREE.MeshBasicMaterial({ side: THREE.BackSide }));
const rightSphere = new THREE.Mesh(sphereGeometry, new THREE.MeshBasicMaterial({ side: THREE.BackSide }));
leftSphere.layers.set(1);
rightSphere.layers.set(2);
scene.add(leftSphere, rightSphere);

const arrowGroup = new THREE.Group();
scene.add(arrowGroup);
const arrowShape = new THREE.Shape([
  new THREE.Vector2(0.35, 0), new THREE.Vector2(-0.1, 0.3), new THREE.Vector2(-0.1, 0.12),
  new THREE.Vector2(-0.35, 0.12), new THREE.Vector2(-0.35, -0.12), new THREE.Vector2(-0.1, -0.12),
  new THREE.Vector2(-0.1, -0.3),
]);
const arrowGeometry = new THREE.ShapeGeometry(arrowShape);
const ARROW_COLOR = new THREE.Color(0xffffff), ARROW_HOT = new THREE.Color(0xffa020);

// VR copy of the minimap: a plane under the gaze at each arrival (overlays do not show in XR).
const minimapTexture = new THREE.CanvasTexture(minimapCanvas);
minimapTexture.colorSpace = THREE.SRGBColorSpace;
const vrMinimap = new THREE.Mesh(new THREE.PlaneGeometry(0.5, 0.5),
  new THREE.MeshBasicMaterial({ map: minimapTexture, transparent: true, opacity: 0.9 }));
const vrMinimapPivot = new THREE.Group();
vrMinimap.position.set(0, -0.75, -0.7);
vrMinimap.rotation.x = -0.9;
vrMinimapPivot.add(vrMinimap);
vrMinimapPivot.visible = false;
scene.add(vrMinimapPivot);

const raycaster = new THREE.Raycaster();

// -- state ----------------------------------------------------------------------------------------
let tour = null;
let nodesById = new Map();
let minimap = null;
let currentNode = null;
let state = 'loading'; // loading | idle | transition
let yaw = 0; // world yaw of the view, CCW from +x (radians)
let pitch = -0.15;
let transition = null; // {arc, video, texture}
let markerWorld = [0, 0];
const transitions = []; // log for the test hook: {source, target, played, error}
const textureCache = new Map();
const textureLoader = new THREE.TextureLoader();

function setStatus(text) { statusEl.textContent = text; }

function loadTexture(url) {
  if (!textureCache.has(url)) {
    textureCache.set(url, new Promise((resolve, reject) => {
      textureLoader.load(url, (tex) => { tex.colorSpace = THREE.SRGBColorSpace; resolve(tex); },
        undefined, () => reject(new Error(`cannot load ${url}`)));
    }));
  }
  return textureCache.get(url);
}

// Top-bottom stereo, left eye on top: each eye samples half of the image.
function halfTexture(tex, top) {
  const half = tex.clone();
  half.repeat.set(1, 0.5);
  half.offset.set(0, top ? 0.5 : 0); // UV v = 1 is the image's top row (flipY)
  half.needsUpdate = true;
  return half;
}

const NO_MEDIA = new THREE.Color(0x3a3a3a); // a node or arc without media: a plain grey sphere

function setSphereMaps(left, right, yawOffset = 0) {
  for (const [mesh, map] of [[leftSphere, left], [rightSphere, right]]) {
    mesh.material.map = map;
    mesh.material.color.set(map ? 0xffffff : NO_MEDIA);
    mesh.material.needsUpdate = true;
    mesh.rotation.y = yawOffset; // a panorama whose longitude 0 points at world yaw `yawOffset`
  }
}

// ?eye=left|right shows one eye of the stereo pair on a desktop (to check stereo panoramas without
// a headset).
const desktopEye = ['left', 'right'].includes(params.get('eye')) ? params.get('eye') : null;

// Show a node's panorama; false when it has none that loads (the sphere turns plain grey, and
// the arrows still work: the graph alone can be explored by teleporting).
async function showPanorama(node) {
  const presenting = renderer.xr.isPresenting;
  const yawOffset = node.yaw || 0;
  if ((presenting || desktopEye) && node.stereo) {
    try {
      const tex = await loadTexture(node.stereo);
      if (!tex.userData.halves) tex.userData.halves = [halfTexture(tex, true), halfTexture(tex, false)];
      const [left, right] = tex.userData.halves;
      if (presenting) setSphereMaps(left, right, yawOffset);
      else setSphereMaps(desktopEye === 'left' ? left : right, null, yawOffset);
      return true;
    } catch (err) {
      console.warn(`${err.message}; showing the mono panorama in both eyes`);
    }
  }
  if (!node.mono && !node.stereo) {
    setSphereMaps(null, null);
    return false;
  }
  try {
    // Without a mono panorama the stereo image would show both eyes stacked: use its left half.
    const tex = node.mono ? await loadTexture(node.mono) : (await loadTexture(node.stereo));
    const map = node.mono ? tex : halfTexture(tex, true);
    setSphereMaps(map, map, yawOffset);
    return true;
  } catch (err) {
    console.warn(`${err.message}; node ${node.id} is shown without a panorama`);
    setSphereMaps(null, null);
    return false;
  }
}

function outgoingArcs(nodeId) {
  return tour.arcs.filter((a) => a.source === nodeId && nodesById.has(a.target));
}

function doorMidpoint(arc) {
  const door = tour.floorplan.openings[arc.door];
  if (!door) return null;
  const [a, b] = door.segment;
  return [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
}

// World yaw from a node towards the door of an arc (towards the target node if the door is unknown).
function arcYaw(arc) {
  const from = nodesById.get(arc.source).position;
  const to = doorMidpoint(arc) || nodesById.get(arc.target).position;
  return Math.atan2(to[1] - from[1], to[0] - from[0]);
}

function buildArrows(node) {
  for (const child of [...arrowGroup.children]) {
    arrowGroup.remove(child);
    child.children[0].material.dispose();
  }
  for (const arc of outgoingArcs(node.id)) {
    const pivot = new THREE.Group();
    pivot.rotation.y = arcYaw(arc); // three's +x rotated by a about +y is world yaw a
    const mesh = new THREE.Mesh(arrowGeometry, new THREE.MeshBasicMaterial({
      color: ARROW_COLOR.clone(), side: THREE.DoubleSide, transparent: true, opacity: 0.9, depthTest: false }));
    mesh.rotation.x = -Math.PI / 2; // lie flat on the floor
    mesh.position.set(ARROW_DISTANCE, -ARROW_DROP, 0);
    mesh.renderOrder = 2;
    mesh.userData.arc = arc;
    pivot.add(mesh);
    arrowGroup.add(pivot);
  }
}

function arrowMeshes() { return arrowGroup.children.map((p) => p.children[0]); }

async function goTo(nodeId) {
  const node = nodesById.get(nodeId);
  if (!node) throw new Error(`no node ${nodeId} in the tour`);
  const shown = await showPanorama(node);
  currentNode = node;
  markerWorld = [node.position[0], node.position[1]];
  buildArrows(node);
  arrowGroup.visible = true;
  vrMinimapPivot.rotation.y = viewYaw() - Math.PI / 2; // the VR minimap panel sits under the gaze
  state = 'idle';
  const room = tour.floorplan.rooms.find((r) => r.id === node.room);
  setStatus(`${room ? room.label : 'room ' + node.room} · node ${node.id}${shown ? '' : ' (no panorama)'}`
    + ' · drag to look, click an arrow to walk');
  drawMinimap();
}

function pathPointAt(path, fraction) {
  if (!path || path.length === 0) return null;
  if (path.length === 1) return path[0];
  const t = Math.min(Math.max(fraction, 0), 1) * (path.length - 1);
  const i = Math.min(Math.floor(t), path.length - 2), f = t - i;
  return [0, 1].map((k) => path[i][k] + f * (path[i + 1][k] - path[i][k]));
}

// Play the arc's 360° video on the spheres, then land at its target node.
function playArc(arc) {
  if (state !== 'idle') return Promise.resolve(false);
  state = 'transition';
  arrowGroup.visible = false;
  const target = nodesById.get(arc.target);
  if (target.mono) loadTexture(target.mono).catch(() => {}); // warm the landing panorama
  const record = { source: arc.source, target: arc.target, played: false, error: null };
  transitions.push(record);
  if (!arc.video) { // no video for this arc: teleport
    return goTo(arc.target).then(() => false);
  }
  const video = document.createElement('video');
  video.muted = true;
  video.playsInline = true;
  video.crossOrigin = 'anonymous';
  video.preload = 'auto';
  video.src = arc.video;
  const texture = new THREE.VideoTexture(video);
  texture.colorSpace = THREE.SRGBColorSpace;
  transition = { arc, video, texture };
  setStatus(`walking to node ${arc.target}…`);

  return new Promise((resolve) => {
    let done = false;
    const finish = async () => {
      if (done) return;
      done = true;
      clearTimeout(guard);
      video.pause();
      transition = null;
      await goTo(arc.target);
      texture.dispose();
      video.removeAttribute('src');
      video.load();
      resolve(record.played);
    };
    // A video that never ends (stalled decoder) must not strand the viewer.
    let guard = setTimeout(finish, 1000 * (3 * (arc.duration_s || 1) + 5));
    video.addEventListener('loadedmetadata', () => {
      if (done || !Number.isFinite(video.duration)) return;
      clearTimeout(guard);
      guard = setTimeout(finish, 1000 * (3 * video.duration + 5));
    }, { once: true });
    video.addEventListener('playing', () => { record.played = true; setSphereMaps(texture, texture); }, { once: true });
    video.addEventListener('ended', finish, { once: true });
    video.addEventListener('error', () => {
      record.error = `cannot play ${arc.video}`;
      console.warn(`${record.error}; jumping to node ${arc.target}`);
      finish();
    }, { once: true });
    video.play().catch((err) => {
      if (!record.error) record.error = String(err);
      console.warn(`video did not start (${err}); jumping to node ${arc.target}`);
      finish();
    });
  });
}

// -- view direction -------------------------------------------------------------------------------
function applyView() {
  pitch = Math.max(-1.45, Math.min(1.45, pitch));
  camera.rotation.y = yaw - Math.PI / 2; // three camera looks along -z; yaw 0 looks along world +x
  camera.rotation.x = pitch;
}

const forward = new THREE.Vector3();
function viewYaw() {
  if (!renderer.xr.isPresenting) return yaw;
  renderer.xr.getCamera().getWorldDirection(forward);
  return Math.atan2(-forward.z, forward.x);
}

function drawMinimap() {
  if (!minimap) return;
  if (transition && transition.video.duration > 0) {
    const p = pathPointAt(transition.arc.path, transition.video.currentTime / transition.video.duration);
    if (p) markerWorld = p;
  }
  minimap.draw(markerWorld, viewYaw());
  minimapTexture.needsUpdate = true;
}

// -- desktop input: drag to look, click an arrow to walk, wheel to zoom ---------------------------
const pointer = { down: false, x: 0, y: 0, startX: 0, startY: 0 };
const ndc = new THREE.Vector2();

function arrowAt(clientX, clientY) {
  const rect = renderer.domElement.getBoundingClientRect();
  ndc.set(((clientX - rect.left) / rect.width) * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const hit = raycaster.intersectObjects(arrowMeshes(), false)[0];
  return hit ? hit.object : null;
}

renderer.domElement.addEventListener('pointerdown', (e) => {
  Object.assign(pointer, { down: true, x: e.clientX, y: e.clientY, startX: e.clientX, startY: e.clientY });
  renderer.domElement.setPointerCapture(e.pointerId);
  renderer.domElement.classList.add('dragging');
});
renderer.domElement.addEventListener('pointermove', (e) => {
  if (pointer.down) {
    const radPerPx = THREE.MathUtils.degToRad(camera.fov) / renderer.domElement.clientHeight;
    yaw += (e.clientX - pointer.x) * radPerPx; // grab the image: drag right turns the view left
    pitch += (e.clientY - pointer.y) * radPerPx;
    pointer.x = e.clientX;
    pointer.y = e.clientY;
    applyView();
  } else if (state === 'idle') {
    renderer.domElement.classList.toggle('over-arrow', !!arrowAt(e.clientX, e.clientY));
  }
});
renderer.domElement.addEventListener('pointerup', (e) => {
  pointer.down = false;
  renderer.domElement.classList.remove('dragging');
  const moved = Math.hypot(e.clientX - pointer.startX, e.clientY - pointer.startY);
  if (moved < CLICK_SLOP_PX && state === 'idle') {
    const arrow = arrowAt(e.clientX, e.clientY);
    if (arrow) playArc(arrow.userData.arc);
  }
});
renderer.domElement.addEventListener('wheel', (e) => {
  e.preventDefault();
  camera.fov = Math.max(30, Math.min(100, camera.fov + e.deltaY * 0.05));
  camera.updateProjectionMatrix();
}, { passive: false });

window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

// -- XR input: controller ray select, or gaze dwell -----------------------------------------------
const rayGeometry = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(0, 0, 0), new THREE.Vector3(0, 0, -5)]);
for (let i = 0; i < 2; i++) {
  const controller = renderer.xr.getController(i);
  controller.add(new THREE.Line(rayGeometry, new THREE.LineBasicMaterial({ color: 0xffa020 })));
  controller.addEventListener('select', () => {
    if (state !== 'idle') return;
    raycaster.setFromXRController(controller);
    const hit = raycaster.intersectObjects(arrowMeshes(), false)[0];
    if (hit) playArc(hit.object.userData.arc);
  });
  scene.add(controller);
}

const gaze = { arrow: null, since: 0 };
const eye = new THREE.Vector3();
function updateGaze(now) {
  for (const mesh of arrowMeshes()) mesh.material.color.copy(ARROW_COLOR);
  if (!renderer.xr.isPresenting || state !== 'idle') { gaze.arrow = null; return; }
  const xrCamera = renderer.xr.getCamera();
  xrCamera.getWorldPosition(eye);
  xrCamera.getWorldDirection(forward);
  raycaster.set(eye, forward);
  const hit = raycaster.intersectObjects(arrowMeshes(), false)[0];
  const arrow = hit ? hit.object : null;
  if (arrow !== gaze.arrow) { gaze.arrow = arrow; gaze.since = now; }
  if (!arrow) return;
  const progress = (now - gaze.since) / 1000 / GAZE_DWELL_S;
  arrow.material.color.copy(ARROW_COLOR).lerp(ARROW_HOT, Math.min(progress, 1));
  if (progress >= 1) { gaze.arrow = null; playArc(arrow.userData.arc); }
}

renderer.xr.addEventListener('sessionstart', () => {
  vrMinimapPivot.visible = true;
  if (currentNode && state === 'idle') showPanorama(currentNode); // switch to the stereo pair
});
renderer.xr.addEventListener('sessionend', () => {
  vrMinimapPivot.visible = false;
  if (currentNode && state === 'idle') showPanorama(currentNode);
});

// -- test hook ------------------------------------------------------------------------------------
const projected = new THREE.Vector3();
window.doorway = {
  get state() { return state; },
  get currentNode() { return currentNode ? currentNode.id : null; },
  get nodes() { return tour ? tour.nodes.map((n) => n.id) : []; },
  get transitions() { return transitions.map((t) => ({ ...t })); },
  get minimapMarker() { return minimap ? { ...minimap.marker } : null; },
  get yaw() { return yaw; },
  goTo: (id) => goTo(id),
  look(newYaw, newPitch = 0) { yaw = newYaw; pitch = newPitch; applyView(); },
  // Turn the view towards the arrow leading to `target`.
  face(target) {
    const arc = outgoingArcs(currentNode.id).find((a) => a.target === target);
    if (!arc) throw new Error(`no arc from node ${currentNode.id} to ${target}`);
    yaw = arcYaw(arc);
    pitch = -0.3;
    applyView();
  },
  // Arrow centres in CSS pixels of the page (onScreen: in front of the camera and inside the view).
  arrows() {
    camera.updateMatrixWorld();
    const rect = renderer.domElement.getBoundingClientRect();
    return arrowMeshes().map((mesh) => {
      mesh.getWorldPosition(projected);
      const inFront = projected.clone().applyMatrix4(camera.matrixWorldInverse).z < 0;
      projected.project(camera);
      const x = rect.left + (projected.x + 1) / 2 * rect.width;
      const y = rect.top + (1 - projected.y) / 2 * rect.height;
      const onScreen = inFront && Math.abs(projected.x) < 1 && Math.abs(projected.y) < 1;
      return { source: mesh.userData.arc.source, target: mesh.userData.arc.target, x, y, onScreen };
    });
  },
  renderer,
};

// -- start ----------------------------------------------------------------------------------------
renderer.setAnimationLoop((now) => {
  updateGaze(now);
  if (transition || renderer.xr.isPresenting) drawMinimap();
  else if (minimap && Math.abs(minimap.marker.heading - yaw) > 1e-3) drawMinimap();
  renderer.render(scene, camera);
});

async function start() {
  const response = await fetch(tourUrl);
  if (!response.ok) throw new Error(`cannot load ${tourUrl} (HTTP ${response.status})`);
  tour = await response.json();
  if (!Array.isArray(tour.nodes) || tour.nodes.length === 0) throw new Error(`${tourUrl} has no nodes`);
  tour.arcs = tour.arcs || [];
  nodesById = new Map(tour.nodes.map((n) => [n.id, n]));
  minimap = new Minimap(minimapCanvas, tour.floorplan, tour.nodes);
  const startId = nodesById.has(tour.start) ? tour.start : tour.nodes[0].id;
  const first = outgoingArcs(startId)[0];
  if (first) yaw = arcYaw(first); // open facing a door
  applyView();
  await goTo(startId);
  document.body.appendChild(VRButton.createButton(renderer));
  if (tour.unreachable && tour.unreachable.length) {
    console.info(`unreachable in this tour: ${tour.unreachable.join('; ')}`);
  }
}

start().catch((err) => {
  state = 'error';
  setStatus(`error: ${err.message}`);
  console.error(err);
});
