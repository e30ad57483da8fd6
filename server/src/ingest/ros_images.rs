//! `sensor_msgs/Image` payloads to camera frames: rgb8/bgr8/rgba8/bgra8/mono8 to RGB,
//! mono16/16UC1 depth through the depth colour map (also used for compressed depth,
//! [`super::ros_compressed`]). Rows are cut at `step` (drivers pad rows), and every size is
//! checked against the data.

use super::cdr::Value;

/// A raw image's pixel layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pixels {
    Rgb8,
    Bgr8,
    Rgba8,
    Bgra8,
    Mono8,
    /// 16-bit depth (`mono16`, `16UC1`), shown through [`colour`].
    Depth16,
}

impl Pixels {
    fn parse(encoding: &str) -> Option<Pixels> {
        Some(match encoding {
            "rgb8" | "8UC3" => Pixels::Rgb8,
            "bgr8" => Pixels::Bgr8,
            "rgba8" => Pixels::Rgba8,
            "bgra8" => Pixels::Bgra8,
            "mono8" | "8UC1" => Pixels::Mono8,
            "mono16" | "16UC1" => Pixels::Depth16,
            _ => return None,
        })
    }

    fn bytes(self) -> usize {
        match self {
            Pixels::Rgb8 | Pixels::Bgr8 => 3,
            Pixels::Rgba8 | Pixels::Bgra8 => 4,
            Pixels::Mono8 => 1,
            Pixels::Depth16 => 2,
        }
    }
}

/// A raw image's shape, the same for every frame of a camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shape {
    pub width: usize,
    pub height: usize,
    pub pixels: Pixels,
    pub big_endian: bool,
    pub step: usize,
}

/// The largest frame read, pixels (a 16k × 4k image).
pub const MAX_PIXELS: usize = 1 << 26;

fn uint(v: &Value<'_, '_>, field: &str) -> Result<usize, String> {
    v.get(field).and_then(Value::num).map(|x| x as usize).ok_or_else(|| format!("has no numeric field {field}"))
}

/// A raw image message's shape and pixel bytes; `Ok(None)` for an encoding not read (the
/// topic is then skipped, with the encoding named).
pub fn raw<'d>(v: &Value<'_, 'd>) -> Result<Result<(Shape, &'d [u8]), String>, String> {
    let encoding = v.get("encoding").and_then(Value::str).ok_or("has no string field encoding")?;
    let Some(pixels) = Pixels::parse(encoding) else {
        return Ok(Err(format!(
            "encoding {encoding:?} is not read (rgb8, bgr8, rgba8, bgra8, mono8, mono16, 16UC1 are)"
        )));
    };
    let (width, height, step) = (uint(v, "width")?, uint(v, "height")?, uint(v, "step")?);
    let big_endian = uint(v, "is_bigendian")? != 0;
    let Some(Value::Bytes(data)) = v.get("data") else { return Err("has no uint8[] field data".into()) };
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_PIXELS {
        return Err(format!("is {width}×{height} pixels (at most {MAX_PIXELS}, none empty)"));
    }
    if step < width * pixels.bytes() || data.len() < step.saturating_mul(height - 1) + width * pixels.bytes() {
        return Err(format!(
            "{encoding} {width}×{height} with step {step} needs {} bytes of data, has {}",
            step.max(width * pixels.bytes()) * height,
            data.len()
        ));
    }
    Ok(Ok((Shape { width, height, pixels, big_endian, step }, data)))
}

fn depth_at(shape: &Shape, data: &[u8], x: usize, y: usize) -> u16 {
    let i = y * shape.step + 2 * x;
    let b = [data[i], data[i + 1]];
    if shape.big_endian { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }
}

/// The smallest and largest non-zero depth of a frame (0 is "no reading").
pub fn depth_range(shape: &Shape, data: &[u8]) -> Option<(u16, u16)> {
    let mut range: Option<(u16, u16)> = None;
    for y in 0..shape.height {
        for x in 0..shape.width {
            let d = depth_at(shape, data, x, y);
            if d != 0 {
                range = Some(range.map_or((d, d), |(lo, hi)| (lo.min(d), hi.max(d))));
            }
        }
    }
    range
}

/// Blue, cyan, green, yellow, red: near to far.
const ANCHORS: [[f64; 3]; 5] =
    [[0.0, 0.0, 255.0], [0.0, 255.0, 255.0], [0.0, 255.0, 0.0], [255.0, 255.0, 0.0], [255.0, 0.0, 0.0]];

/// The colour of depth `d` on a camera whose readings span `lo..=hi`: black for no reading
/// (0, NaN), else linear through [`ANCHORS`] over `hi - lo` (1 when `hi = lo`)
/// (docs/formats.md; the fixtures' generators compute the same).
pub fn colour(d: f64, lo: f64, hi: f64) -> [u8; 3] {
    if !(d.is_finite() && d > 0.0) {
        return [0, 0, 0];
    }
    let span = if hi > lo { hi - lo } else { 1.0 };
    let v = ((d - lo) / span).clamp(0.0, 1.0) * 4.0;
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "v is in 0..=4")]
    let i = (v.floor() as usize).min(3);
    let f = v - i as f64;
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "a blend of 0..=255")]
    let c = |ch: usize| (ANCHORS[i][ch] + (ANCHORS[i + 1][ch] - ANCHORS[i][ch]) * f + 0.5).floor() as u8;
    [c(0), c(1), c(2)]
}

/// A raw frame as `height × width × 3` RGB bytes; depth through [`colour`] on `range`.
pub fn to_rgb(shape: &Shape, data: &[u8], range: (f64, f64)) -> Vec<u8> {
    let (w, h) = (shape.width, shape.height);
    let mut out = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let row = &data[y * shape.step..y * shape.step + w * shape.pixels.bytes()];
        match shape.pixels {
            Pixels::Rgb8 => out.extend_from_slice(row),
            Pixels::Bgr8 => row.chunks_exact(3).for_each(|p| out.extend([p[2], p[1], p[0]])),
            Pixels::Rgba8 => row.chunks_exact(4).for_each(|p| out.extend([p[0], p[1], p[2]])),
            Pixels::Bgra8 => row.chunks_exact(4).for_each(|p| out.extend([p[2], p[1], p[0]])),
            Pixels::Mono8 => row.iter().for_each(|&g| out.extend([g, g, g])),
            Pixels::Depth16 => {
                (0..w).for_each(|x| out.extend(colour(f64::from(depth_at(shape, data, x, y)), range.0, range.1)))
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_map_ends_and_row_padding() {
        assert_eq!(colour(0.0, 10.0, 20.0), [0, 0, 0]);
        assert_eq!(colour(f64::NAN, 10.0, 20.0), [0, 0, 0]);
        assert_eq!(colour(10.0, 10.0, 20.0), [0, 0, 255]);
        assert_eq!(colour(20.0, 10.0, 20.0), [255, 0, 0]);
        assert_eq!(colour(15.0, 10.0, 20.0), [0, 255, 0]);
        assert_eq!(colour(0.75, 0.5, 1.5), [0, 255, 255], "metres too");
        // bgr8, 2×1, rows padded to 8 bytes.
        let shape = Shape { width: 2, height: 2, pixels: Pixels::Bgr8, big_endian: false, step: 8 };
        let data = [1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0];
        assert_eq!(to_rgb(&shape, &data, (0.0, 0.0)), [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
    }
}
