//! `sensor_msgs/CompressedImage` payloads: JPEG (kept byte for byte), PNG (decoded: colour
//! as it is stored, grey expanded, 16-bit grey as depth) and image_transport's
//! `compressedDepth` (a 12-byte `ConfigHeader` — int32 format, float32 depthParam[2], in the
//! recorder's byte order, little-endian on every platform ROS 2 runs on — then a 16-bit PNG:
//! the depth itself for `16UC1`, or for `32FC1` the inverse depth quantized with the two
//! parameters, `depth = A / (v - B)`, 0 meaning no reading).
//!
//! The `format` text says which. Colour order: image_transport's `"rgb8; png compressed bgr8"`
//! names the array OpenCV was given (BGR); OpenCV writes a PNG of the true colours, so the PNG
//! is read as any PNG is (RGB), never swapped.

use super::cdr::Value;
use super::ros_images::MAX_PIXELS;

/// A decoded frame's pixels.
#[derive(Debug)]
pub enum PixelData {
    /// `height × width × 3` bytes.
    Rgb(Vec<u8>),
    /// Depth in the sensor's unit (mm for 16UC1), 0 = no reading.
    Depth16(Vec<u16>),
    /// Depth in metres, NaN = no reading.
    DepthF32(Vec<f32>),
}

/// What a topic's frames are decoded to: the same for every frame of a camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decoded {
    Rgb,
    Depth16,
    DepthF32,
}

/// A decoded (PNG or compressedDepth) frame.
#[derive(Debug)]
pub struct Pixels {
    pub width: usize,
    pub height: usize,
    pub data: PixelData,
}

/// A CompressedImage frame.
pub enum Frame<'d> {
    Jpeg(&'d [u8]),
    Pixels(Pixels),
}

impl Pixels {
    /// What the frame decodes to.
    pub fn kind(&self) -> Decoded {
        match self.data {
            PixelData::Rgb(_) => Decoded::Rgb,
            PixelData::Depth16(_) => Decoded::Depth16,
            PixelData::DepthF32(_) => Decoded::DepthF32,
        }
    }

    /// The smallest and largest reading of a depth frame (none for colour, or no reading).
    pub fn depth_range(&self) -> Option<(f64, f64)> {
        let values: Box<dyn Iterator<Item = f64>> = match &self.data {
            PixelData::Rgb(_) => return None,
            PixelData::Depth16(d) => Box::new(d.iter().filter(|v| **v != 0).map(|v| f64::from(*v))),
            PixelData::DepthF32(d) => Box::new(d.iter().map(|v| f64::from(*v)).filter(|v| v.is_finite() && *v > 0.0)),
        };
        values.fold(None, |r, v| Some(r.map_or((v, v), |(lo, hi): (f64, f64)| (lo.min(v), hi.max(v)))))
    }

    /// The frame as RGB bytes; depth through the colour map over `range`.
    pub fn to_rgb(&self, range: (f64, f64)) -> Vec<u8> {
        let colour = |d: f64| super::ros_images::colour(d, range.0, range.1);
        match &self.data {
            PixelData::Rgb(rgb) => rgb.clone(),
            PixelData::Depth16(d) => d.iter().flat_map(|v| colour(f64::from(*v))).collect(),
            PixelData::DepthF32(d) => d.iter().flat_map(|v| colour(f64::from(*v))).collect(),
        }
    }
}

/// What the `format` text names: JPEG, PNG, compressedDepth (16-bit or float), or why it is
/// not read.
enum Kind {
    Jpeg,
    Png,
    Depth { float: bool },
}

fn kind(format: &str) -> Result<Kind, String> {
    let f = format.to_ascii_lowercase();
    if f.contains("compresseddepth") {
        if f.contains("rvl") {
            return Err(format!("CompressedImage format {format:?} is not read (compressedDepth png is)"));
        }
        let encoding = f.split(';').next().unwrap_or("").trim();
        return match encoding {
            "16uc1" | "mono16" => Ok(Kind::Depth { float: false }),
            "32fc1" => Ok(Kind::Depth { float: true }),
            _ => Err(format!(
                "CompressedImage format {format:?}: compressedDepth of {encoding:?} is not read (16UC1, 32FC1 are)"
            )),
        };
    }
    if f.contains("png") {
        return Ok(Kind::Png);
    }
    if f.contains("jpeg") || f.contains("jpg") {
        return Ok(Kind::Jpeg);
    }
    Err(format!("CompressedImage format {format:?} is not read (JPEG, PNG and compressedDepth png are)"))
}

const PNG_MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// A PNG as (width, height, channels, 16-bit, samples — big-endian for 16-bit).
fn decode_png(bytes: &[u8]) -> Result<(usize, usize, usize, bool, Vec<u8>), String> {
    if !bytes.starts_with(&PNG_MAGIC) {
        return Err("the data is not a PNG (no PNG signature)".into());
    }
    let limits = png::Limits { bytes: MAX_PIXELS * 8 };
    let mut dec = png::Decoder::new_with_limits(std::io::Cursor::new(bytes), limits);
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| format!("the PNG does not decode: {e}"))?;
    let (w, h) = (reader.info().width as usize, reader.info().height as usize);
    if w == 0 || h == 0 || w.saturating_mul(h) > MAX_PIXELS {
        return Err(format!("the PNG is {w}×{h} pixels (at most {MAX_PIXELS}, none empty)"));
    }
    let mut buf = vec![0u8; reader.output_buffer_size().ok_or("the PNG is too large")?];
    let out = reader.next_frame(&mut buf).map_err(|e| format!("the PNG does not decode: {e}"))?;
    buf.truncate(out.buffer_size());
    let channels = match out.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err("indexed PNG was not expanded".into()),
    };
    let wide = out.bit_depth == png::BitDepth::Sixteen;
    let row = w * channels * if wide { 2 } else { 1 };
    if out.line_size != row || buf.len() != row * h {
        return Err(format!("the PNG's rows are {} bytes, expected {row}", out.line_size));
    }
    Ok((w, h, channels, wide, buf))
}

fn samples16(bytes: &[u8]) -> Vec<u16> {
    bytes.chunks_exact(2).map(|b| u16::from_be_bytes([b[0], b[1]])).collect()
}

/// A colour or grey PNG: RGB (alpha dropped; 16-bit colour to its high byte), or 16-bit grey
/// as depth (as `mono16` raw images are).
fn png_frame(bytes: &[u8]) -> Result<Pixels, String> {
    let (width, height, channels, wide, buf) = decode_png(bytes)?;
    let data = match (channels, wide) {
        (1, true) => PixelData::Depth16(samples16(&buf)),
        (_, true) => {
            let px = samples16(&buf);
            PixelData::Rgb(rgb(&px.iter().map(|v| v.to_be_bytes()[0]).collect::<Vec<u8>>(), channels))
        }
        (_, false) => PixelData::Rgb(rgb(&buf, channels)),
    };
    Ok(Pixels { width, height, data })
}

fn rgb(px: &[u8], channels: usize) -> Vec<u8> {
    match channels {
        1 => px.iter().flat_map(|&g| [g, g, g]).collect(),
        2 => px.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0]]).collect(),
        3 => px.to_vec(),
        _ => px.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
    }
}

fn depth_frame(data: &[u8], float: bool) -> Result<Pixels, String> {
    if data.len() < 12 + PNG_MAGIC.len() {
        return Err(format!(
            "compressedDepth data of {} bytes is shorter than its 12-byte header and a PNG",
            data.len()
        ));
    }
    let f32_at = |i: usize| f32::from_le_bytes([data[i], data[i + 1], data[i + 2], data[i + 3]]);
    let (a, b) = (f32_at(4), f32_at(8));
    let (width, height, channels, wide, buf) = decode_png(&data[12..])?;
    if channels != 1 || !wide {
        return Err(format!(
            "the compressedDepth PNG has {channels} channel(s) of {} bits, expected 1 of 16",
            if wide { 16 } else { 8 }
        ));
    }
    let v = samples16(&buf);
    if !float {
        return Ok(Pixels { width, height, data: PixelData::Depth16(v) });
    }
    if !(a.is_finite() && b.is_finite() && a != 0.0) {
        return Err(format!("the compressedDepth header's quantization parameters {a}, {b} are not usable"));
    }
    // compressed_depth_image_transport's decoder: depth = A / (v - B) in float32; 0 = none.
    let depth = v.iter().map(|&q| if q == 0 { f32::NAN } else { a / (f32::from(q) - b) }).collect();
    Ok(Pixels { width, height, data: PixelData::DepthF32(depth) })
}

/// A CompressedImage message's frame; `Ok(Err(why))` for a format not read (the topic is then
/// skipped, with the format named). A payload that does not decode as its format says is an
/// outer `Err` (the bag is refused).
pub fn read<'d>(v: &Value<'_, 'd>) -> Result<Result<Frame<'d>, String>, String> {
    let format = v.get("format").and_then(Value::str).ok_or("has no string field format")?;
    let Some(Value::Bytes(data)) = v.get("data") else { return Err("has no uint8[] field data".into()) };
    let kind = match kind(format) {
        Ok(k) => k,
        Err(why) => return Ok(Err(why)),
    };
    let frame = match kind {
        Kind::Jpeg => {
            if data.len() < 4 || data[..2] != [0xFF, 0xD8] {
                return Err(format!("format {format:?} but the data is not a JPEG (no start-of-image marker)"));
            }
            Frame::Jpeg(data)
        }
        Kind::Png => Frame::Pixels(png_frame(data).map_err(|e| format!("format {format:?}: {e}"))?),
        Kind::Depth { float } => {
            Frame::Pixels(depth_frame(data, float).map_err(|e| format!("format {format:?}: {e}"))?)
        }
    };
    Ok(Ok(frame))
}
