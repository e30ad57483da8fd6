//! Drawing the demo scene: flat shapes into an RGB buffer, plus the frame index as a pixel
//! code and as digits.

use super::signals::{Plan, State};

/// Bits in the frame code.
pub const FRAME_CODE_BITS: usize = 12;

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize, bg: [u8; 3]) -> Canvas {
        let mut px = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            px.extend_from_slice(&bg);
        }
        Canvas { w, h, px }
    }

    fn rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3]) {
        let clamp = |v: f64, m: usize| (v.max(0.0) as usize).min(m);
        let (x0, x1) = (clamp(x0.min(x1), self.w), clamp(x0.max(x1), self.w));
        let (y0, y1) = (clamp(y0.min(y1), self.h), clamp(y0.max(y1), self.h));
        for y in y0..y1 {
            let row = &mut self.px[(y * self.w + x0) * 3..(y * self.w + x1) * 3];
            for p in row.chunks_exact_mut(3) {
                p.copy_from_slice(&c);
            }
        }
    }

    /// The frame index as 12 blocks of 8×8 (white = 1), bit 0 at the left.
    fn code(&mut self, k: usize) {
        for b in 0..FRAME_CODE_BITS {
            let c = if (k >> b) & 1 == 1 { [255, 255, 255] } else { [0, 0, 0] };
            self.rect((8 * b) as f64, 0.0, (8 * b + 8) as f64, 8.0, c);
        }
    }

    /// The frame index in 3×5 digits, scaled, at the top right.
    fn digits(&mut self, k: usize) {
        const FONT: [u16; 10] = [0x7B6F, 0x2492, 0x73E7, 0x73CF, 0x5BC9, 0x79CF, 0x79EF, 0x7249, 0x7BEF, 0x7BCF];
        let text = k.to_string();
        let scale = 3.0;
        let x0 = self.w as f64 - (text.len() as f64 * 4.0 + 1.0) * scale - 4.0;
        self.rect(x0 - 3.0, 2.0, self.w as f64 - 2.0, 2.0 + 7.0 * scale, [20, 20, 20]);
        for (i, ch) in text.bytes().enumerate() {
            let glyph = FONT[usize::from(ch - b'0')];
            for row in 0..5 {
                for col in 0..3 {
                    if glyph >> (14 - (row * 3 + col)) & 1 == 1 {
                        let x = x0 + (i as f64 * 4.0 + col as f64) * scale;
                        let y = 5.0 + row as f64 * scale;
                        self.rect(x, y, x + scale, y + scale, [250, 250, 250]);
                    }
                }
            }
        }
    }
}

/// Reads the frame code back from an RGB image (for tests of frame accuracy).
pub fn read_frame_code(rgb: &[u8], width: usize) -> usize {
    (0..FRAME_CODE_BITS)
        .map(|b| {
            let mut sum = 0usize;
            for y in 2..6 {
                for x in 8 * b + 2..8 * b + 6 {
                    let p = (y * width + x) * 3;
                    sum += usize::from(rgb[p]) + usize::from(rgb[p + 1]) + usize::from(rgb[p + 2]);
                }
            }
            usize::from(sum / 48 > 128) << b
        })
        .sum()
}

/// The front camera: the table from above and in front, the tray, the cube and the gripper.
pub fn front(plan: &Plan, s: &State, k: usize, w: usize, h: usize) -> Vec<u8> {
    let mut c = Canvas::new(w, h, [196, 186, 170]);
    let (fw, fh) = (w as f64, h as f64);
    let to_px = |p: (f64, f64), lift: f64| (p.0 * fw, fh * 0.25 + p.1 * fh * 0.7 - lift * fh * 0.3);
    // Back wall and table edge.
    c.rect(0.0, 0.0, fw, fh * 0.22, [150, 168, 180]);
    c.rect(0.0, fh * 0.22, fw, fh * 0.24, [120, 100, 80]);
    // Tray.
    let (tx, ty) = to_px(plan.target, 0.0);
    c.rect(tx - fw * 0.11, ty - fh * 0.07, tx + fw * 0.11, ty + fh * 0.07, [236, 236, 232]);
    c.rect(tx - fw * 0.10, ty - fh * 0.06, tx + fw * 0.10, ty + fh * 0.06, [250, 250, 248]);
    // Shadow, cube.
    let cube_px = fw * 0.06;
    let (cx, cy) = to_px(s.cube, s.cube_height);
    let (sx, sy) = to_px(s.cube, 0.0);
    c.rect(sx - cube_px * 0.6, sy + cube_px * 0.3, sx + cube_px * 0.6, sy + cube_px * 0.6, [150, 142, 130]);
    c.rect(cx - cube_px / 2.0, cy - cube_px / 2.0, cx + cube_px / 2.0, cy + cube_px / 2.0, plan.colour.1);
    // Gripper: a wrist bar and two fingers whose gap follows the width.
    let (gx, gy) = to_px(s.gripper, s.height);
    let gap = s.width / 0.08 * cube_px * 0.9 + cube_px * 0.15;
    c.rect(gx - 4.0, 0.0, gx + 4.0, gy - cube_px * 0.9, [70, 70, 78]);
    c.rect(gx - gap - 6.0, gy - cube_px * 0.95, gx + gap + 6.0, gy - cube_px * 0.7, [45, 45, 52]);
    c.rect(gx - gap - 6.0, gy - cube_px * 0.8, gx - gap, gy + cube_px * 0.45, [40, 40, 46]);
    c.rect(gx + gap, gy - cube_px * 0.8, gx + gap + 6.0, gy + cube_px * 0.45, [40, 40, 46]);
    c.code(k);
    c.digits(k);
    c.px
}

/// The side camera: the front view seen from the other side of the table (mirrored), with
/// its own frame code.
pub fn side(plan: &Plan, s: &State, k: usize, w: usize, h: usize) -> Vec<u8> {
    let mirror = |p: (f64, f64)| (1.0 - p.0, p.1);
    let plan = Plan { start: mirror(plan.start), target: mirror(plan.target), ..plan.clone() };
    let s = State { gripper: mirror(s.gripper), cube: mirror(s.cube), ..*s };
    let mut px = front(&plan, &s, k, w, h);
    // A darker back wall tells the two views apart at a glance.
    for p in px[..w * (h / 5) * 3].chunks_exact_mut(3).skip(w * 8) {
        p[0] /= 2;
        p[1] /= 2;
    }
    let mut c = Canvas { w, h, px };
    c.code(k);
    c.digits(k);
    c.px
}

/// The wrist camera: looking down between the fingers; the cube grows as the gripper nears.
pub fn wrist(plan: &Plan, s: &State, k: usize, w: usize, h: usize) -> Vec<u8> {
    let mut c = Canvas::new(w, h, [176, 166, 150]);
    let (fw, fh) = (w as f64, h as f64);
    let zoom = 1.0 + 3.0 * (1.0 - s.height.clamp(0.0, 1.0));
    let rel = |p: (f64, f64)| (fw / 2.0 + (p.0 - s.gripper.0) * fw * zoom, fh / 2.0 + (p.1 - s.gripper.1) * fh * zoom);
    let (tx, ty) = rel(plan.target);
    c.rect(tx - 0.11 * fw * zoom, ty - 0.09 * fh * zoom, tx + 0.11 * fw * zoom, ty + 0.09 * fh * zoom, [248, 248, 246]);
    let size = 0.06 * fw * zoom * (1.0 + s.cube_height * 0.5);
    let (cx, cy) = if s.held { (fw / 2.0, fh / 2.0) } else { rel(s.cube) };
    c.rect(cx - size / 2.0, cy - size / 2.0, cx + size / 2.0, cy + size / 2.0, plan.colour.1);
    let gap = s.width / 0.08 * fw * 0.22 + fw * 0.04;
    c.rect(fw / 2.0 - gap - fw * 0.05, fh * 0.3, fw / 2.0 - gap, fh, [38, 38, 44]);
    c.rect(fw / 2.0 + gap, fh * 0.3, fw / 2.0 + gap + fw * 0.05, fh, [38, 38, 44]);
    c.code(k);
    c.digits(k);
    c.px
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_code_reads_back() {
        let mut c = Canvas::new(160, 40, [120, 30, 200]);
        for k in [0, 1, 5, 1234, 4095] {
            c.code(k);
            assert_eq!(read_frame_code(&c.px, 160), k);
        }
    }
}
