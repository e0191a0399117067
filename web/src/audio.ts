/**
 * Sound through one AudioContext. Browsers only let a page make sound after a user
 * gesture, hence the explicit "Tap to start" screen that calls unlock().
 */
export class AudioPlayer {
  private context: AudioContext | null = null;
  private readonly buffers = new Map<string, Promise<AudioBuffer | null>>();
  private current: AudioBufferSourceNode | null = null;

  constructor(private readonly fetchImpl: typeof fetch = (...args) => fetch(...args)) {}

  get unlocked(): boolean {
    return this.context?.state === 'running';
  }

  /** Must run inside a click/tap/key handler: resume the context and play silence. */
  async unlock(): Promise<boolean> {
    try {
      this.context ??= new AudioContext();
      const silent = this.context.createBuffer(1, 1, this.context.sampleRate);
      const source = this.context.createBufferSource();
      source.buffer = silent;
      source.connect(this.context.destination);
      source.start();
      await this.context.resume();
    } catch {
      return false; // no audio device: the study still runs, silently
    }
    return this.unlocked;
  }

  /** Start fetching and decoding a sound, so that play() can start at once. */
  preload(url: string): void {
    void this.load(url);
  }

  /** Play a sound and resolve when it ends; failures resolve too (never block a trial). */
  async play(url: string | null | undefined): Promise<void> {
    if (!url || !this.context) return;
    const buffer = await this.load(url);
    if (!buffer) return;
    this.current?.stop();
    const source = this.context.createBufferSource();
    source.buffer = buffer;
    source.connect(this.context.destination);
    this.current = source;
    await new Promise<void>((resolve) => {
      source.onended = () => resolve();
      source.start();
    });
  }

  private load(url: string): Promise<AudioBuffer | null> {
    let buffer = this.buffers.get(url);
    if (!buffer) {
      buffer = this.decode(url);
      this.buffers.set(url, buffer);
    }
    return buffer;
  }

  private async decode(url: string): Promise<AudioBuffer | null> {
    try {
      this.context ??= new AudioContext();
      const response = await this.fetchImpl(url);
      if (!response.ok) throw new Error(`HTTP ${response.status}`);
      return await this.context.decodeAudioData(await response.arrayBuffer());
    } catch (error) {
      this.buffers.delete(url); // let a later attempt retry
      console.warn('babblelab: sound unavailable', url, error);
      return null;
    }
  }
}
