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

/// Decodes a JPEG for its thumbnail: at the smallest scale of 1/8, 1/4, 1/2 or 1 (a
/// shortened inverse DCT) that is still at least [`THUMB_WIDTH`] wide, so a 640-wide frame
/// costs a quarter-size decode. Strict: every coefficient is still entropy-decoded and a
/// truncated or corrupt frame fails, as [`decode`] would. Returns the reduced image and the
/// full width and height from the header.
///
/// Decoded by zune-jpeg on the calling thread (SIMD colour conversion and IDCT): the parser
/// child already runs one such call per encoder thread, and jpeg-decoder's own threads (three
/// per image wider than 128 pixels, started per image) made a 240×320 frame cost 4.5 ms
/// (`cairn bench ingest-small`, docs/benchmarks.md).
pub fn decode_for_thumbnail(jpeg: &[u8]) -> Result<(Decoded, (usize, usize)), String> {
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::{DecoderOptions, JpegScale};
    let options = DecoderOptions::default().set_strict_mode(true).set_max_width(1 << 16).set_max_height(1 << 16);
    let mut d = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(jpeg), options);
    d.decode_headers().map_err(|e| format!("not a readable JPEG: {e}"))?;
    let (width, height) = d.dimensions().ok_or("JPEG without a header")?;
    if width * height > 64 * 1024 * 1024 {
        return Err(format!("JPEG of {width}×{height} pixels is too large"));
    }
    let gray = match d.input_colorspace() {
        Some(ColorSpace::Luma) => true,
        Some(ColorSpace::YCbCr | ColorSpace::RGB) => false,
        other => return Err(format!("unsupported JPEG colour space {other:?}")),
    };
    let out = if gray { ColorSpace::Luma } else { ColorSpace::RGB };
    let scale = [(1, JpegScale::Eighth), (2, JpegScale::Quarter), (4, JpegScale::Half)]
        .into_iter()
        .find(|(n, _)| (width * n).div_ceil(8) >= THUMB_WIDTH)
        .map(|(_, s)| s);
    // The same decoder, its headers and Huffman tables kept (building them again was 3 % of
    // a small-file ingest).
    d.set_options(options.jpeg_set_out_colorspace(out).jpeg_set_scale(scale));
    let pixels = d.decode().map_err(|e| format!("JPEG decoding failed: {e}"))?;
    let (w, h) = d.output_dimensions().ok_or("JPEG without a header")?;
    let rgb = if gray { pixels.iter().flat_map(|&g| [g, g, g]).collect() } else { pixels };
    if rgb.len() != w * h * 3 {
        return Err(format!("JPEG decoding gave {} bytes for {w}×{h} pixels", rgb.len()));
    }
    Ok((Decoded { rgb, width: w, height: h }, (width, height)))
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

/// The thumbnail's size for an image of `width × height`: [`THUMB_WIDTH`] wide (never
/// wider than the image), the aspect ratio kept.
pub fn thumb_size(width: usize, height: usize) -> (usize, usize) {
    let tw = THUMB_WIDTH.min(width).max(1);
    (tw, (height * tw / width.max(1)).max(1))
}

/// A box-filtered thumbnail of an RGB image, [`THUMB_WIDTH`] wide, as JPEG.
pub fn thumbnail(rgb: &[u8], width: usize, height: usize) -> Result<Vec<u8>, String> {
    let (tw, th) = thumb_size(width, height);
    thumbnail_sized(rgb, width, height, tw, th)
}

/// A box-filtered `tw × th` thumbnail of an RGB image of `width × height`, as JPEG (the
/// image may be a reduced decode of a larger one: the size is the full image's).
pub fn thumbnail_sized(rgb: &[u8], width: usize, height: usize, tw: usize, th: usize) -> Result<Vec<u8>, String> {
    if rgb.len() != width * height * 3 {
        return Err(format!("an image of {width}×{height} pixels has {} bytes", rgb.len()));
    }
    if (tw, th) == (width, height) {
        // A reduced-scale decode that is already the thumbnail's size (a 320-wide frame at
        // 1/2): every box is one pixel.
        return encode_rgb(rgb, tw, th, THUMB_QUALITY);
    }
    encode_rgb(&box_filter(rgb, width, height, tw, th), tw, th, THUMB_QUALITY)
}

/// The source span `[lo, hi)` of output position `i` of `n` over `len` source positions
/// (never empty).
fn span(i: usize, n: usize, len: usize) -> (usize, usize) {
    let lo = i * len / n;
    (lo, ((i + 1) * len / n).max(lo + 1))
}

/// Each output pixel the mean (truncated) of its source box. Rows first: the box's source
/// rows are summed into one row of sums, then each output column sums its span of it, so a
/// source pixel is read once per output row instead of once per box with its index and
/// bounds recomputed (the per-box loop was a quarter of a small-file ingest's CPU).
fn box_filter(rgb: &[u8], width: usize, height: usize, tw: usize, th: usize) -> Vec<u8> {
    let mut out = vec![0u8; tw * th * 3];
    let columns: Vec<(usize, usize)> = (0..tw).map(|x| span(x, tw, width)).collect();
    let mut sums = vec![0u32; width * 3];
    for (y, out_row) in out.chunks_exact_mut(tw * 3).enumerate() {
        let (y0, y1) = span(y, th, height);
        sums.fill(0);
        for row in rgb[y0 * width * 3..y1 * width * 3].chunks_exact(width * 3) {
            sums.iter_mut().zip(row).for_each(|(s, &v)| *s += u32::from(v));
        }
        for (px, &(x0, x1)) in out_row.chunks_exact_mut(3).zip(&columns) {
            let n = u32::try_from((y1 - y0) * (x1 - x0)).unwrap_or(u32::MAX);
            let mut sum = [0u32; 3];
            for s in sums[x0 * 3..x1 * 3].chunks_exact(3) {
                sum.iter_mut().zip(s).for_each(|(a, &b)| *a += b);
            }
            px.iter_mut().zip(sum).for_each(|(p, s)| *p = u8::try_from(s / n).unwrap_or(u8::MAX));
        }
    }
    out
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

    /// A frame with edges and gradients, as a render has them.
    fn scene(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .flat_map(|i| {
                let (x, y) = (i % w, i / w);
                let checker = ((x / 23 + y / 17) % 2 * 90) as u8;
                [(x * 255 / w) as u8 / 2 + checker, (y * 255 / h) as u8, ((x ^ y) % 200) as u8]
            })
            .collect()
    }

    /// The box filter as first written, one box at a time: the reference for [`box_filter`].
    fn box_filter_per_box(rgb: &[u8], width: usize, height: usize, tw: usize, th: usize) -> Vec<u8> {
        let mut out = vec![0u8; tw * th * 3];
        for y in 0..th {
            let (y0, y1) = (y * height / th, ((y + 1) * height / th).max(y * height / th + 1));
            for x in 0..tw {
                let (x0, x1) = (x * width / tw, ((x + 1) * width / tw).max(x * width / tw + 1));
                let mut sum = [0u32; 3];
                for sy in y0..y1 {
                    for px in rgb[(sy * width + x0) * 3..(sy * width + x1) * 3].chunks_exact(3) {
                        for c in 0..3 {
                            sum[c] += u32::from(px[c]);
                        }
                    }
                }
                let n = ((y1 - y0) * (x1 - x0)) as u32;
                for c in 0..3 {
                    out[(y * tw + x) * 3 + c] = (sum[c] / n) as u8;
                }
            }
        }
        out
    }

    #[test]
    fn the_box_filter_equals_the_per_box_reference() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for (w, h, tw, th) in [
            (320, 240, 160, 120),
            (640, 480, 160, 120),
            (333, 250, 160, 120),
            (161, 7, 160, 3),
            (5, 5, 3, 2),
            (1280, 720, 160, 90),
            (100, 80, 100, 80),
        ] {
            let rgb: Vec<u8> = (0..w * h * 3).map(|_| next() as u8).collect();
            assert_eq!(box_filter(&rgb, w, h, tw, th), box_filter_per_box(&rgb, w, h, tw, th), "{w}×{h} → {tw}×{th}");
        }
    }

    #[test]
    fn a_thumbnail_from_a_reduced_decode_matches_one_from_the_full_decode() {
        for (w, h) in [(640, 480), (320, 240), (333, 250), (1280, 720), (120, 90)] {
            let jpeg = encode_rgb(&scene(w, h), w, h, 90).expect("encode");
            let full = decode(&jpeg).expect("decode");
            let want = decode(&thumbnail(&full.rgb, w, h).expect("thumb")).expect("decode thumb");
            let (small, size) = decode_for_thumbnail(&jpeg).expect("reduced decode");
            assert_eq!(size, (w, h), "the full size comes from the header");
            assert!(small.width >= THUMB_WIDTH.min(w) && small.width <= w, "{w}: decoded {} wide", small.width);
            if w >= 4 * THUMB_WIDTH {
                assert!(small.width < w / 2, "{w}: a large frame is decoded at a reduced scale");
            }
            let (tw, th) = thumb_size(w, h);
            let got = decode(&thumbnail_sized(&small.rgb, small.width, small.height, tw, th).expect("thumb"))
                .expect("decode thumb");
            assert_eq!((got.width, got.height), (want.width, want.height), "{w}×{h}");
            let diffs: Vec<f64> =
                got.rgb.iter().zip(&want.rgb).map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs()).collect();
            let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
            // Where the reduced image is an integer multiple of the thumbnail, both box filters
            // average the same source areas; otherwise their phases differ, which the scene's
            // pixel-scale texture (the blue channel) shows more than footage would.
            let exact = (w / THUMB_WIDTH.min(w)) * THUMB_WIDTH.min(w) == w;
            let bound = if exact { 4.0 } else { 8.0 };
            eprintln!("{w}×{h}: mean difference {mean:.2} levels (bound {bound})");
            assert!(mean < bound, "{w}×{h}: mean difference {mean:.2} levels");
        }
        let mut bad = encode_rgb(&scene(320, 240), 320, 240, 90).expect("encode");
        let n = bad.len();
        bad.truncate(n / 2);
        assert!(decode_for_thumbnail(&bad).is_err(), "a truncated frame fails");
    }
}
