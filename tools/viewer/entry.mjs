// What view.html uses of three.js, bundled by esbuild into one classic script (global
// EnvmotionThree) so the page runs from file:// with no module loading at all.
// SPDX-License-Identifier: MIT
export {
  REVISION, WebGLRenderer, Scene, PerspectiveCamera, Color, Fog, HemisphereLight, DirectionalLight,
  AmbientLight, GridHelper, Mesh, InstancedMesh, LineSegments, Group, Object3D, Vector2, Vector3, Quaternion,
  Matrix4, BoxGeometry, SphereGeometry, CylinderGeometry, CapsuleGeometry, PlaneGeometry, EdgesGeometry,
  BufferGeometry, BufferAttribute, Float32BufferAttribute, MeshStandardMaterial, MeshBasicMaterial,
  MeshLambertMaterial, LineBasicMaterial, DoubleSide, SRGBColorSpace,
} from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
