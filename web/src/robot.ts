/**
 * A Reachy-like humanoid built in code. Every joint is an Object3D named by its
 * Reachy SDK joint name, so a gesture file drives it directly:
 * `robot.root.getObjectByName('neck_pitch')`.
 *
 * The robot faces +z. Sign conventions match babblelab/bodies/gestures.py:
 * neck_pitch > 0 looks down, shoulder/elbow pitch < 0 raise the arm forward / bend
 * the elbow, r_shoulder_roll < 0 and l_shoulder_roll > 0 spread the arms, and a
 * positive antenna angle lowers that antenna outward.
 */
import * as THREE from 'three';
import type { JointTarget, Pose } from './gesturePlayer';

type Axis = 'x' | 'y' | 'z';

/** Rotation axis and sign of each joint in this body's frame. */
const JOINT_AXES: Record<string, { axis: Axis; sign: 1 | -1 }> = {
  neck_yaw: { axis: 'y', sign: 1 },
  neck_pitch: { axis: 'x', sign: 1 },
  neck_roll: { axis: 'z', sign: 1 },
  l_antenna: { axis: 'z', sign: -1 },
  r_antenna: { axis: 'z', sign: 1 },
};
for (const side of ['l', 'r']) {
  Object.assign(JOINT_AXES, {
    [`${side}_shoulder_pitch`]: { axis: 'x', sign: 1 },
    [`${side}_shoulder_roll`]: { axis: 'z', sign: 1 },
    [`${side}_arm_yaw`]: { axis: 'y', sign: 1 },
    [`${side}_elbow_pitch`]: { axis: 'x', sign: 1 },
    [`${side}_forearm_yaw`]: { axis: 'y', sign: 1 },
    [`${side}_wrist_pitch`]: { axis: 'x', sign: 1 },
    [`${side}_wrist_roll`]: { axis: 'z', sign: 1 },
    [`${side}_gripper`]: { axis: 'z', sign: side === 'l' ? -1 : 1 },
  });
}

export const JOINT_NAMES: readonly string[] = Object.keys(JOINT_AXES);

const COLORS = {
  shell: 0xf4f4f2,
  joint: 0x3b3f46,
  face: 0x15171c,
  eye: 0x2a6fdb,
  accent: 0xf08a24,
};

const DEG = Math.PI / 180;

export interface Robot extends JointTarget {
  root: THREE.Group;
  joints: ReadonlyMap<string, THREE.Object3D>;
  /** Where the robot's eye camera sits, just in front of its face. */
  eyeSocket: THREE.Object3D;
  /** World position of the point between the grippers where given objects are held. */
  handOver: THREE.Vector3;
  setPose(pose: Pose): void;
  resetPose(): void;
  /** Idle "breathing": a slow rise of chest and shoulders; phase in seconds. */
  breathe(seconds: number, amount: number): void;
}

function material(color: number, roughness = 0.55): THREE.MeshStandardMaterial {
  return new THREE.MeshStandardMaterial({ color, roughness, metalness: 0.05 });
}

function mesh(geometry: THREE.BufferGeometry, mat: THREE.Material, position?: [number, number, number]): THREE.Mesh {
  const m = new THREE.Mesh(geometry, mat);
  if (position) m.position.set(...position);
  return m;
}

function joint(name: string, parent: THREE.Object3D, position: [number, number, number]): THREE.Object3D {
  const j = new THREE.Object3D();
  j.name = name;
  j.position.set(...position);
  parent.add(j);
  return j;
}

function buildHead(neckRoll: THREE.Object3D, side: (name: string) => THREE.Object3D): THREE.Object3D {
  const head = new THREE.Group();
  head.name = 'head';
  head.position.y = 0.15;
  head.scale.setScalar(1.25); // a large head reads as young and friendly
  neckRoll.add(head);
  const shell = mesh(new THREE.SphereGeometry(0.13, 40, 28), material(COLORS.shell, 0.35));
  shell.scale.set(1.05, 0.88, 0.95);
  head.add(shell);
  const face = mesh(new THREE.SphereGeometry(0.118, 40, 28), material(COLORS.face, 0.2), [0, -0.005, 0.022]);
  face.scale.set(1.0, 0.62, 0.92);
  head.add(face);
  for (const x of [-0.045, 0.045]) {
    const ring = mesh(new THREE.TorusGeometry(0.03, 0.007, 12, 32), material(COLORS.eye, 0.3), [x, 0, 0.118]);
    (ring.material as THREE.MeshStandardMaterial).emissive.setHex(COLORS.eye);
    (ring.material as THREE.MeshStandardMaterial).emissiveIntensity = 0.6;
    head.add(ring);
    head.add(mesh(new THREE.SphereGeometry(0.022, 20, 14), material(0x05060a, 0.1), [x, 0, 0.112]));
    head.add(mesh(new THREE.SphereGeometry(0.007, 10, 8), material(0xffffff, 0.1), [x + 0.008, 0.009, 0.131]));
  }
  for (const s of ['l', 'r'] as const) {
    const x = s === 'l' ? 0.06 : -0.06;
    const pivot = side(`${s}_antenna`);
    pivot.position.set(x, 0.1, -0.01);
    head.add(pivot);
    pivot.add(mesh(new THREE.CylinderGeometry(0.006, 0.009, 0.15, 10), material(COLORS.joint), [0, 0.075, 0]));
    pivot.add(mesh(new THREE.SphereGeometry(0.016, 14, 10), material(COLORS.accent, 0.4), [0, 0.155, 0]));
  }
  const eyeSocket = new THREE.Object3D();
  eyeSocket.name = 'eye_socket';
  eyeSocket.position.set(0, 0, 0.16);
  head.add(eyeSocket);
  return eyeSocket;
}

function buildArm(s: 'l' | 'r', shoulderMount: THREE.Object3D): void {
  const out = s === 'l' ? 1 : -1;
  const shell = material(COLORS.shell, 0.4);
  const dark = material(COLORS.joint);
  const pitch = joint(`${s}_shoulder_pitch`, shoulderMount, [out * 0.25, 0, 0]);
  pitch.add(mesh(new THREE.SphereGeometry(0.05, 20, 14), dark));
  const roll = joint(`${s}_shoulder_roll`, pitch, [0, 0, 0]);
  const yaw = joint(`${s}_arm_yaw`, roll, [0, -0.02, 0]);
  yaw.add(mesh(new THREE.CapsuleGeometry(0.042, 0.2, 6, 16), shell, [0, -0.13, 0]));
  const elbow = joint(`${s}_elbow_pitch`, yaw, [0, -0.27, 0]);
  elbow.add(mesh(new THREE.SphereGeometry(0.04, 16, 12), dark));
  const forearm = joint(`${s}_forearm_yaw`, elbow, [0, 0, 0]);
  forearm.add(mesh(new THREE.CapsuleGeometry(0.036, 0.17, 6, 16), shell, [0, -0.12, 0]));
  const wristPitch = joint(`${s}_wrist_pitch`, forearm, [0, -0.235, 0]);
  wristPitch.add(mesh(new THREE.SphereGeometry(0.028, 14, 10), dark));
  const wristRoll = joint(`${s}_wrist_roll`, wristPitch, [0, 0, 0]);
  wristRoll.add(mesh(new THREE.BoxGeometry(0.05, 0.05, 0.04), dark, [0, -0.035, 0]));
  // A fixed finger and a moving one, like Reachy's parallel gripper.
  wristRoll.add(mesh(new THREE.BoxGeometry(0.012, 0.07, 0.03), shell, [-out * 0.018, -0.09, 0]));
  const gripper = joint(`${s}_gripper`, wristRoll, [out * 0.018, -0.06, 0]);
  gripper.add(mesh(new THREE.BoxGeometry(0.012, 0.07, 0.03), shell, [0, -0.03, 0]));
}

export function buildRobot(): Robot {
  const root = new THREE.Group();
  root.name = 'robot';
  const shell = material(COLORS.shell, 0.4);
  root.add(mesh(new THREE.CylinderGeometry(0.09, 0.16, 0.62, 32), material(COLORS.joint, 0.6), [0, 0.31, -0.02]));
  const chest = new THREE.Group();
  chest.name = 'chest';
  chest.position.y = 0.62;
  root.add(chest);
  const torso = mesh(new THREE.CapsuleGeometry(0.17, 0.26, 8, 32), shell, [0, 0.28, 0]);
  torso.scale.set(1.15, 1, 0.75);
  chest.add(torso);
  chest.add(mesh(new THREE.CircleGeometry(0.05, 32), material(COLORS.accent, 0.4), [0, 0.36, 0.131]));
  const shoulders = new THREE.Group();
  shoulders.name = 'shoulders';
  shoulders.position.y = 0.5;
  chest.add(shoulders);
  buildArm('l', shoulders);
  buildArm('r', shoulders);
  const neckBase = new THREE.Group();
  neckBase.position.y = 0.58;
  chest.add(neckBase);
  neckBase.add(mesh(new THREE.CylinderGeometry(0.035, 0.05, 0.08, 16), material(COLORS.joint), [0, 0.02, 0]));
  const yaw = joint('neck_yaw', neckBase, [0, 0.04, 0]);
  const pitch = joint('neck_pitch', yaw, [0, 0, 0]);
  const roll = joint('neck_roll', pitch, [0, 0, 0]);
  const eyeSocket = buildHead(roll, (name) => {
    const o = new THREE.Object3D();
    o.name = name;
    return o;
  });

  const joints = new Map<string, THREE.Object3D>();
  root.traverse((o) => {
    if (o.name in JOINT_AXES) joints.set(o.name, o);
  });

  function setJointDegrees(name: string, degrees: number): void {
    const j = joints.get(name);
    const spec = JOINT_AXES[name];
    if (j && spec) j.rotation[spec.axis] = spec.sign * degrees * DEG;
  }

  return {
    root,
    joints,
    eyeSocket,
    handOver: new THREE.Vector3(0, 1.0, 0.36),
    setJointDegrees,
    setPose(pose) {
      for (const [name, degrees] of Object.entries(pose)) setJointDegrees(name, degrees);
    },
    resetPose() {
      for (const name of joints.keys()) setJointDegrees(name, 0);
    },
    breathe(seconds, amount) {
      const rise = Math.sin((seconds / 4.2) * 2 * Math.PI) * amount;
      chest.scale.set(1 + rise * 0.01, 1 + rise * 0.015, 1 + rise * 0.01);
      shoulders.position.y = 0.5 + rise * 0.006;
    },
  };
}
