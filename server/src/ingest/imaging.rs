//! Image coding at ingest: JPEG encoding of raw frames, JPEG decoding, and thumbnails.

use jpeg_encoder::{ColorType, Encoder};

/// JPEG quality for frames that arrive raw (encoded once, at ingest).
pub const FRAME_QUALITY: u8 = 90;
/// JPEG quality for thumbnails.
pub const THUMB_QUALITY: u8 = 75;
/// Thumbnail width in pixels (height keeps the aspect ratio).
pub const THUMB_WIDTH: usize = 160;

/// Encodes an RGB frame (`h × w × 3` bytes) as JPEG.
pub fn encode_rgb(rgb: &[u8], width: usize, height: usize, quality: u8) -> Result<Vec<u8>, String> {
    let (w, h) = (
        u16::try_from(width).map_err(|_| "frame too wide for JPEG")?,
        u16::try_from(height).map_err(|_| "frame too tall for JPEG")?,
    );
    let mut out = Vec::with_capacity(width * height / 4);
    Encoder::new(&mut out, quality)
        .encode(rgb, w, h, ColorType::Rgb)
        .map_err(|e| format!("JPEG encoding failed: {e}"))?;
    Ok(out)
}

/// A decoded image: RGB bytes and dimensions.
pub struct Decoded {
    /// `height × width × 3` bytes.
    pub rgb: Vec<u8>,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
}

/// Decodes a JPEG to RGB (grayscale is expanded). Refuses absurd dimensions before
/// allocating.
pub fn decode(jpeg: &[u8]) -> Result<Decoded, String> {
    let mut d = jpeg_decoder::Decoder::new(jpeg);
    d.read_info().map_err(|e| format!("not a readable JPEG: {e}"))?;
    let info = d.info().ok_or("JPEG without a header")?;
    let (width, height) = (usize::from(info.width), usize::from(info.height));
    if width * height > 64 * 1024 * 1024 {
        return Err(format!("JPEG of {width}×{height} pixels is too large"));
    }
    d.set_max_decoding_buffer_size(width * height * 4 + 1024);
    let pixels = d.decode().map_err(|e| format!("JPEG decoding failed: {e}"))?;
    let rgb = match info.pixel_format {
        jpeg_decoder::PixelFormat::RGB24 => pixels,
        jpeg_decoder::PixelFormat::L8 => pixels.iter().flat_map(|&g| [g, g, g]).collect(),
        other => return Err(format!("unsupported JPEG pixel format {other:?}")),
    };
    Ok(Decoded { rgb, width, height })
}

/// The JPEG's width and height from its header, without decoding.
pub fn dimensions(jpeg: &[u8]) -> Result<(usize, usize), String> {
    let mut d = jpeg_decoder::Decoder::new(jpeg);
    d.read_info().map_err(|e| format!("not a readable JPEG: {e}"))?;
    let info = d.info().ok_or("JPEG without a header")?;
    Ok((usize::from(info.width), usize::from(info.height)))
}

/// Swaps the R and B channels in place (for OpenCV-written JPEGs of RGB arrays).
pub fn swap_rb(rgb: &mut [u8]) {
    for px in rgb.chunks_exact_mut(3) {
        px.swap(0, 2);
    }
}

/// A box-filtered thumbnail of an RGB image, [`THUMB_WIDTH`] wide, as JPEG.
pub fn thumbnail(rgb: &[u8], width: usize, height: usize) -> Result<Vec<u8>, String> {
    let tw = THUMB_WIDTH.min(width).max(1);
    let th = (height * tw / width.max(1)).max(1);
    let mut out = vec![0u8; tw * th * 3];
    for y in 0..th {
        let (y0, y1) = (y * height / th, ((y + 1) * height / th).max(y * height / th + 1));
        for x in 0..tw {
            let (x0, x1) = (x * width / tw, ((x + 1) * width / tw).max(x * width / tw + 1));
            let mut sum = [0u32; 3];
            for sy in y0..y1 {
                let row = &rgb[(sy * width + x0) * 3..(sy * width + x1) * 3];
                for px in row.chunks_exact(3) {
                    for c in 0..3 {
                        sum[c] += u32::from(px[c]);
                    }
                }
            }
            let n = u32::try_from((y1 - y0) * (x1 - x0)).unwrap_or(1).max(1);
            for c in 0..3 {
                out[(y * tw + x) * 3 + c] = u8::try_from(sum[c] / n).unwrap_or(255);
            }
        }
    }
    encode_rgb(&out, tw, th, THUMB_QUALITY)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_decode_and_thumbnail() {
        let (w, h) = (64, 48);
        let rgb: Vec<u8> = (0..w * h).flat_map(|i| [200u8, (i % 256) as u8, 30]).collect();
        let jpeg = encode_rgb(&rgb, w, h, 95).expect("encode");
        assert_eq!(dimensions(&jpeg).expect("dims"), (w, h));
        let d = decode(&jpeg).expect("decode");
        assert_eq!((d.width, d.height, d.rgb.len()), (w, h, w * h * 3));
        let mean_r = d.rgb.chunks_exact(3).map(|p| f64::from(p[0])).sum::<f64>() / (w * h) as f64;
        assert!((mean_r - 200.0).abs() < 3.0, "{mean_r}");
        let mut px = vec![1, 2, 3, 4, 5, 6];
        swap_rb(&mut px);
        assert_eq!(px, [3, 2, 1, 6, 5, 4]);
        let t = decode(&thumbnail(&d.rgb, w, h).expect("thumb")).expect("decode thumb");
        assert_eq!((t.width, t.height), (64, 48), "never upscaled");
        assert!(decode(b"not a jpeg").is_err());
    }
}
