/**
 * Gestures are data: keyframes in degrees and seconds under Reachy joint names,
 * read from src/babblelab/bodies/gestures/*.json (shared with the Python side).
 *
 * Reading rule, identical to babblelab.bodies.gestures.pose_at: the first keyframe
 * (t = 0) names every joint the gesture moves; later keyframes name only what
 * changes and the other joints hold their previous value; joints move linearly
 * between keyframes and hold after the last one.
 */
import sad from '@gestures/sad.json';
import antennaWag from '@gestures/antenna_wag.json';
import happyArms from '@gestures/happy_arms.json';
import headNod from '@gestures/head_nod.json';
import type { Expression } from './types';

export type Pose = Record<string, number>;

export interface Keyframe {
  t: number;
  joints: Pose;
}

export interface Gesture {
  name: string;
  duration: number;
  keyframes: Keyframe[];
}

/** Check the parts of the format the player relies on; Python validates the rest. */
export function parseGesture(raw: unknown): Gesture {
  const g = raw as Gesture;
  if (!g || typeof g.name !== 'string' || !(g.duration > 0) || !Array.isArray(g.keyframes) || g.keyframes.length === 0) {
    throw new Error('gesture: needs name, positive duration and keyframes');
  }
  if (g.keyframes[0].t !== 0) throw new Error(`gesture ${g.name}: first keyframe must be at t = 0`);
  g.keyframes.forEach((k, i) => {
    if (i > 0 && !(k.t > g.keyframes[i - 1].t)) throw new Error(`gesture ${g.name}: keyframe ${i} is not later`);
  });
  return { name: g.name, duration: g.duration, keyframes: g.keyframes.map((k) => ({ t: k.t, joints: { ...k.joints } })) };
}

export const GESTURES: Readonly<Record<Expression, Gesture>> = {
  sad: parseGesture(sad),
  antenna_wag: parseGesture(antennaWag),
  happy_arms: parseGesture(happyArms),
  head_nod: parseGesture(headNod),
};

/** The full pose at each keyframe, carrying unnamed joints forward. */
export function fullPoses(gesture: Gesture): Pose[] {
  let current: Pose = {};
  return gesture.keyframes.map((k) => (current = { ...current, ...k.joints }));
}

/** Joint angles (degrees) at time t seconds, clamped to [0, duration]. */
export function poseAt(gesture: Gesture, t: number, poses: Pose[] = fullPoses(gesture)): Pose {
  const time = Math.min(Math.max(t, 0), gesture.duration);
  const frames = gesture.keyframes;
  let i = 0;
  while (i + 1 < frames.length && frames[i + 1].t <= time) i += 1;
  if (i === frames.length - 1) return { ...poses[i] };
  const f = (time - frames[i].t) / (frames[i + 1].t - frames[i].t);
  const a = poses[i];
  const b = poses[i + 1];
  const pose: Pose = {};
  for (const joint of Object.keys(a)) pose[joint] = a[joint] + (b[joint] - a[joint]) * f;
  return pose;
}

/** Anything with joints addressable by Reachy name, such as the browser robot. */
export interface JointTarget {
  setJointDegrees(joint: string, degrees: number): void;
}

export interface PlayOptions {
  /** Scale of every angle around rest (0); below 1 for a gentler gesture. */
  amplitude?: number;
  /** Playback rate; above 1 shortens the gesture. */
  speed?: number;
}

interface Playing {
  gesture: Gesture;
  poses: Pose[];
  amplitude: number;
  speed: number;
  startMs: number | null;
  done: () => void;
}

/**
 * Plays one gesture at a time onto a JointTarget, driven by the render loop's clock.
 * The gesture's clock starts at the first update after play(), so the first frame
 * of the animation is the frame in which it is first applied.
 */
export class GesturePlayer {
  private current: Playing | null = null;

  get playing(): boolean {
    return this.current !== null;
  }

  play(gesture: Gesture, options: PlayOptions = {}): Promise<void> {
    this.stop();
    return new Promise<void>((done) => {
      this.current = {
        gesture,
        poses: fullPoses(gesture),
        amplitude: options.amplitude ?? 1,
        speed: options.speed ?? 1,
        startMs: null,
        done,
      };
    });
  }

  /** Finish the current gesture at once (its promise resolves). */
  stop(): void {
    const current = this.current;
    this.current = null;
    current?.done();
  }

  /** The pose for this frame, or null when nothing plays; ends finished gestures. */
  sample(nowMs: number): { pose: Pose; first: boolean } | null {
    const c = this.current;
    if (!c) return null;
    const first = c.startMs === null;
    if (first) c.startMs = nowMs;
    const t = ((nowMs - (c.startMs ?? nowMs)) / 1000) * c.speed;
    const pose = scalePose(poseAt(c.gesture, t, c.poses), c.amplitude);
    if (t >= c.gesture.duration) this.stop();
    return { pose, first };
  }

  /** Apply this frame's pose to the body; true on the gesture's first frame. */
  update(nowMs: number, body: JointTarget): boolean {
    const frame = this.sample(nowMs);
    if (!frame) return false;
    for (const [joint, degrees] of Object.entries(frame.pose)) body.setJointDegrees(joint, degrees);
    return frame.first;
  }
}

export function scalePose(pose: Pose, amplitude: number): Pose {
  if (amplitude === 1) return pose;
  const scaled: Pose = {};
  for (const [joint, degrees] of Object.entries(pose)) scaled[joint] = degrees * amplitude;
  return scaled;
}
