// pointstyle view: one cloud or mesh with orbit controls, beside its style image.
// Everything it needs is in this page: three.js (importmap, data: URLs) and the data
// (#pointstyle-data, base64 arrays). Colours are shown as stored: no colour management,
// unlit by default (the "shading" box adds a mild head light to a mesh).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const D = JSON.parse(document.getElementById('pointstyle-data').textContent);
const $ = (id) => document.getElementById(id);

function fail(message) {
  const e = $('error');
  e.textContent = 'pointstyle view: ' + message;
  e.hidden = false;
  document.body.dataset.state = 'error';
}
window.addEventListener('error', (ev) => fail(ev.message || String(ev)));

function bytes(b64) {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out;
}
const f32 = (b64) => new Float32Array(bytes(b64).buffer);
const u32 = (b64) => new Uint32Array(bytes(b64).buffer);

// the text around the view
$('info').replaceChildren(...[D.title, ...D.info].map((line, i) => {
  const el = document.createElement(i === 0 ? 'b' : 'div');
  el.textContent = line;
  return el;
}));
if (D.style) {
  const img = $('style-img');
  img.addEventListener('load', () => {  // a small style shown large: its pixels, not a blur
    if (img.naturalWidth < img.clientWidth) img.style.imageRendering = 'pixelated';
  });
  img.src = D.style.src;
  $('style-caption').textContent = D.style.caption;
  $('style').hidden = false;
}

// values in, colours out unchanged
THREE.ColorManagement.enabled = false;
const host = $('view');
let renderer;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true });
} catch (err) {
  fail('this browser cannot draw WebGL (' + err.message + ')');
  throw err;
}
renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
renderer.setPixelRatio(window.devicePixelRatio || 1);
host.prepend(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(1, 1, 1);
const FOV = 35;
const camera = new THREE.PerspectiveCamera(FOV, 1, 0.01, 100);

const geometry = new THREE.BufferGeometry();
const position = f32(D.position);
geometry.setAttribute('position', new THREE.BufferAttribute(position, 3));
if (D.color) geometry.setAttribute('color', new THREE.BufferAttribute(bytes(D.color), 3, true));
if (D.uv) geometry.setAttribute('uv', new THREE.BufferAttribute(f32(D.uv), 2));
if (D.index) geometry.setIndex(new THREE.BufferAttribute(u32(D.index), 1));
geometry.computeBoundingSphere();
const radius = Math.max(geometry.boundingSphere.radius, 1e-9);

let pointsMaterial = null;
const splat = { radius: { value: 0 }, projZ: { value: new THREE.Vector2() } };  // the splats' shader uniforms
let shaded = null, unlit = null, mesh = null;
const headlight = new THREE.DirectionalLight(0xffffff, Math.PI * 0.35);
let pending = 0;  // textures still decoding

if (D.kind === 'points') {
  // round splats the size of the cloud's spacing (world units: they shrink and grow with the zoom),
  // each shaped as a sphere in depth (its centre nearer than its rim), so where splats overlap a
  // pixel shows the point whose centre is nearest, as pointstyle.render does, not scales
  pointsMaterial = new THREE.PointsMaterial({ vertexColors: !!D.color, color: D.color ? 0xffffff : 0x808080,
                                              sizeAttenuation: true });
  pointsMaterial.onBeforeCompile = (shader) => {
    shader.uniforms.splatRadius = splat.radius;
    shader.uniforms.projZ = splat.projZ;
    shader.vertexShader = shader.vertexShader
      .replace('void main() {', 'varying float vViewZ;\nvoid main() {')
      .replace('#include <project_vertex>', '#include <project_vertex>\n\tvViewZ = mvPosition.z;');
    shader.fragmentShader = shader.fragmentShader
      .replace('void main() {', 'uniform float splatRadius;\nuniform vec2 projZ;\nvarying float vViewZ;\nvoid main() {')
      .replace('#include <alphatest_fragment>', [
        'vec2 splatXY = 2.0 * gl_PointCoord - 1.0;',
        'float splatR2 = dot(splatXY, splatXY);',
        'if (splatR2 > 1.0) discard;',
        'float splatZ = vViewZ + splatRadius * sqrt(1.0 - splatR2);',
        'gl_FragDepth = 0.5 * (projZ.x * splatZ + projZ.y) / (-splatZ) + 0.5;',
      ].join('\n'));
  };
  scene.add(new THREE.Points(geometry, pointsMaterial));
  $('size-tool').hidden = false;
} else {
  const common = { vertexColors: !!D.color, side: THREE.DoubleSide,
                   color: (D.color || D.texture) ? 0xffffff : 0xb0b0b0 };
  unlit = new THREE.MeshBasicMaterial(common);
  shaded = new THREE.MeshLambertMaterial(common);
  if (D.texture) {
    pending += 1;
    const tex = new THREE.TextureLoader().load(D.texture, () => { pending -= 1; render(); },
                                               undefined, () => fail('the texture could not be decoded'));
    tex.wrapS = tex.wrapT = THREE.RepeatWrapping;  // as pointstyle reads UVs (mod 1)
    tex.anisotropy = renderer.capabilities.getMaxAnisotropy();
    unlit.map = shaded.map = tex;
  }
  geometry.computeVertexNormals();
  mesh = new THREE.Mesh(geometry, D.shade ? shaded : unlit);
  scene.add(mesh);
  scene.add(new THREE.AmbientLight(0xffffff, Math.PI * 0.65));
  scene.add(headlight, headlight.target);
  const box = $('shade');
  box.checked = !!D.shade;
  box.addEventListener('change', () => { mesh.material = box.checked ? shaded : unlit; render(); });
  $('shade-tool').hidden = false;
}

const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', () => render());
let moved = false;  // until the user moves the view, a resized window gets the first view again
controls.addEventListener('start', () => { moved = true; });

// the first view: as pointstyle's renders (views chosen from the object about its up; an image-like flat
// cloud from straight above), at the distance where every point is in the frame
function home() {
  // D.home: the first of pointstyle.render.auto_views, about the result's up (Python chose both)
  const towards = new THREE.Vector3(...D.home.towards).normalize();
  camera.up.set(...D.home.up);
  const right = new THREE.Vector3().crossVectors(camera.up, towards).normalize();
  const up = new THREE.Vector3().crossVectors(towards, right);
  const tanV = Math.tan(THREE.MathUtils.degToRad(FOV / 2)) * 0.9;  // a margin of 5 % each side
  const tanH = tanV * camera.aspect;
  let dist = 0;
  for (let i = 0; i < position.length; i += 3) {
    const x = position[i], y = position[i + 1], z = position[i + 2];
    const px = x * right.x + y * right.y + z * right.z;
    const py = x * up.x + y * up.y + z * up.z;
    const pz = x * towards.x + y * towards.y + z * towards.z;
    dist = Math.max(dist, pz + Math.abs(px) / tanH, pz + Math.abs(py) / tanV);
  }
  dist = Math.max(dist, radius * 0.05);
  camera.position.copy(towards).multiplyScalar(dist);
  camera.near = Math.max(dist - radius, dist * 0.01) * 0.5;
  camera.far = (dist + radius) * 50;
  camera.updateProjectionMatrix();
  controls.target.set(0, 0, 0);
  controls.update();
  moved = false;
  render();
}

function pointSize() {
  if (!pointsMaterial) return;
  const diameter = D.spacing * 3.0 * Math.pow(2, Number($('size').value));  // world units
  // gl_PointSize = size * (height / 2) / depth: a splat of that diameter on the screen
  pointsMaterial.size = diameter / Math.tan(THREE.MathUtils.degToRad(FOV / 2));
  splat.radius.value = diameter / 2;
  const e = camera.projectionMatrix.elements;  // view-space z to clip z and w
  splat.projZ.value.set(e[10], e[14]);
}

function render() {
  pointSize();
  headlight.position.copy(camera.position);
  headlight.target.position.copy(controls.target);
  renderer.render(scene, camera);
  if (!pending && document.body.dataset.state !== 'error') document.body.dataset.state = 'ready';
}

function resize() {
  const w = Math.max(host.clientWidth, 1), h = Math.max(host.clientHeight, 1);
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}

$('size').addEventListener('input', () => render());
$('reset').addEventListener('click', () => home());
window.addEventListener('keydown', (ev) => { if (ev.key === 'r' || ev.key === 'R') home(); });
window.addEventListener('resize', () => { resize(); if (moved) render(); else home(); });
resize();
home();
