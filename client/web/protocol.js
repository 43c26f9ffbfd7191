// The gridleap stream protocol (proto/frame.md, proto/schemas): the binary frame decoder and
// the client messages. Plain ES module; runs in browsers and in node (the vector tests).

export const PROTOCOL_VERSION = 1;
export const FRAME_MAGIC = 0x52464c47; // "GLFR"
export const FRAME_HEADER_SIZE = 48;
export const FLAG_CONVERGED = 1;
export const FLAG_MOVING = 2;
const CODECS = { 1: "jpeg", 2: "png" };

export class FrameError extends Error {
  constructor(field, message) {
    super(message);
    this.field = field;
  }
}

// bytes: ArrayBuffer or Uint8Array holding one whole binary message.
export function decodeFrame(bytes) {
  const u8 = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
  if (u8.length < FRAME_HEADER_SIZE)
    throw new FrameError("header", `frame: ${u8.length} bytes, shorter than the 48-byte header`);
  const v = new DataView(u8.buffer, u8.byteOffset, u8.byteLength);
  if (v.getUint32(0, true) !== FRAME_MAGIC) throw new FrameError("magic", "frame: bad magic");
  const version = v.getUint16(4, true);
  if (version !== PROTOCOL_VERSION) throw new FrameError("version", `frame: unknown protocol version ${version}`);
  const headerSize = v.getUint16(6, true);
  if (headerSize < FRAME_HEADER_SIZE) throw new FrameError("header_size", `frame: header_size ${headerSize} below 48`);
  const codecByte = v.getUint8(28);
  if (!(codecByte in CODECS)) throw new FrameError("codec", `frame: unknown codec ${codecByte}`);
  const flags = v.getUint16(18, true);
  const header = {
    version,
    header_size: headerSize,
    seq: v.getUint32(8, true),
    input: v.getUint32(12, true),
    pass: v.getUint16(16, true),
    flags,
    converged: (flags & FLAG_CONVERGED) !== 0,
    moving: (flags & FLAG_MOVING) !== 0,
    width: v.getUint32(20, true),
    height: v.getUint32(24, true),
    codec: CODECS[codecByte],
    quality: v.getUint8(29),
    server_time_us: Number(v.getBigUint64(32, true)),
    payload_length: v.getUint32(40, true),
    render_us: v.getUint32(44, true),
  };
  if (u8.length < headerSize || u8.length - headerSize !== header.payload_length)
    throw new FrameError("payload_length",
      `frame: payload_length ${header.payload_length} does not match the ${u8.length}-byte message`);
  return { header, payload: u8.subarray(headerSize) };
}

export function mimeType(codec) {
  return codec === "png" ? "image/png" : "image/jpeg";
}

// Client messages, as the schemas in proto/schemas want them.
export const msg = {
  hello: (token) => (token ? { type: "hello", protocol: PROTOCOL_VERSION, token, client: "gridleap-web" }
                           : { type: "hello", protocol: PROTOCOL_VERSION, client: "gridleap-web" }),
  open: (dataset, id) => ({ type: "open", dataset, id }),
  camera: (camera, id, moving) => ({ type: "camera", camera, id, moving }),
  tf: (tf, id) => ({ type: "tf", tf, id }),
  viewport: (width, height, dpr, id) => ({ type: "viewport", width, height, dpr, id }),
  options: (o) => ({ type: "options", ...o }),
  ack: (seq) => ({ type: "ack", seq }),
};
