/**
 * The robot's eye: a second camera at the robot's head that renders what the robot
 * looks at into a 256×256 offscreen target, read back as a PNG for the server's
 * perception (the same pixels a physical robot's camera would provide).
 */
import * as THREE from 'three';

export const EYE_SIZE = 256;

export class RobotEye {
  readonly camera = new THREE.PerspectiveCamera(38, 1, 0.02, 10);
  private readonly target: THREE.WebGLRenderTarget;
  private readonly pixels = new Uint8Array(EYE_SIZE * EYE_SIZE * 4);

  constructor(private readonly socket: THREE.Object3D) {
    this.target = new THREE.WebGLRenderTarget(EYE_SIZE, EYE_SIZE, { samples: 0 });
    // Store sRGB bytes, as a camera would deliver them.
    this.target.texture.colorSpace = THREE.SRGBColorSpace;
  }

  /** Aim from the head at `object` and frame it, then render and encode as base64 PNG. */
  capture(renderer: THREE.WebGLRenderer, scene: THREE.Scene, object: THREE.Object3D): string {
    this.aimAt(object);
    const previous = renderer.getRenderTarget();
    renderer.setRenderTarget(this.target);
    renderer.render(scene, this.camera);
    renderer.readRenderTargetPixels(this.target, 0, 0, EYE_SIZE, EYE_SIZE, this.pixels);
    renderer.setRenderTarget(previous);
    return encodePng(this.pixels);
  }

  private aimAt(object: THREE.Object3D): void {
    const sphere = new THREE.Box3().setFromObject(object).getBoundingSphere(new THREE.Sphere());
    this.socket.getWorldPosition(this.camera.position);
    this.camera.lookAt(sphere.center);
    // Frame the object with a margin, like a robot looking at what it holds.
    const distance = this.camera.position.distanceTo(sphere.center);
    const fov = 2 * Math.atan((sphere.radius * 1.5) / Math.max(distance, 1e-3));
    this.camera.fov = THREE.MathUtils.clamp(THREE.MathUtils.radToDeg(fov), 15, 70);
    this.camera.updateProjectionMatrix();
    this.camera.updateMatrixWorld();
  }

  dispose(): void {
    this.target.dispose();
  }
}

/** WebGL rows start at the bottom; flip them into a canvas and encode as PNG. */
function encodePng(rgba: Uint8Array): string {
  const canvas = document.createElement('canvas');
  canvas.width = EYE_SIZE;
  canvas.height = EYE_SIZE;
  const ctx = canvas.getContext('2d');
  if (!ctx) throw new Error('2D canvas unavailable');
  const image = ctx.createImageData(EYE_SIZE, EYE_SIZE);
  const row = EYE_SIZE * 4;
  for (let y = 0; y < EYE_SIZE; y += 1) {
    image.data.set(rgba.subarray((EYE_SIZE - 1 - y) * row, (EYE_SIZE - y) * row), y * row);
  }
  ctx.putImageData(image, 0, 0);
  return canvas.toDataURL('image/png').replace(/^data:image\/png;base64,/, '');
}
