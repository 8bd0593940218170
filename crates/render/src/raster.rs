//! The GIF: the scene (the same shapes as the SVG) rasterised by a small anti-aliased painter (coverage
//! from the distance to each shape's edge, text through `ab_glyph` with the shipped DejaVu Sans)
//! and encoded with the `gif` crate, one frame per step, looping.
use std::path::Path;

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};

use crate::episode::Episode;
use crate::error::RenderError;
use crate::scene::{self, Anchor, Shape, Stroke};
use crate::style::{Rgb, Style};

/// DejaVu Sans (Bitstream Vera license, assets/fonts/DejaVuSans-LICENSE.txt).
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// NeuQuant sampling factor (1 best, 30 fastest; 10 is the `gif` crate's default).
const QUANTIZE_SPEED: i32 = 10;

/// An RGB image being painted, one f32 triple per pixel (0..=255, sRGB values blended as SVG
/// renderers blend them).
#[derive(Clone)]
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[f32; 3]>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Canvas { w, h, px: vec![[255.0; 3]; w * h] }
    }

    #[inline]
    fn blend(&mut self, x: usize, y: usize, c: Rgb, a: f32) {
        if a <= 0.0 || x >= self.w || y >= self.h {
            return;
        }
        let a = a.min(1.0);
        let p = &mut self.px[y * self.w + x];
        for (ch, v) in p.iter_mut().zip([c.0, c.1, c.2]) {
            *ch += (v as f32 - *ch) * a;
        }
    }

    /// Paint `alpha * coverage(px, py)` over the pixels of a bounding box (pixel centres passed).
    fn cover(&mut self, bbox: (f64, f64, f64, f64), c: Rgb, alpha: f64, coverage: impl Fn(f64, f64) -> f64) {
        let (x0, y0, x1, y1) = bbox;
        let clip = |v: f64, hi: usize| (v.floor().max(0.0) as usize).min(hi);
        let (xa, xb) = (clip(x0 - 1.0, self.w), clip(x1 + 2.0, self.w));
        let (ya, yb) = (clip(y0 - 1.0, self.h), clip(y1 + 2.0, self.h));
        for y in ya..yb {
            for x in xa..xb {
                let k = coverage(x as f64 + 0.5, y as f64 + 0.5);
                if k > 0.0 {
                    self.blend(x, y, c, (alpha * k.min(1.0)) as f32);
                }
            }
        }
    }

    fn to_rgb8(&self) -> Vec<u8> {
        self.px.iter().flat_map(|p| p.map(|v| v.round().clamp(0.0, 255.0) as u8)).collect()
    }
}

/// Coverage of a pixel whose centre is `d` px inside (d > 0) or outside an edge.
#[inline]
fn edge(d: f64) -> f64 {
    (d + 0.5).clamp(0.0, 1.0)
}

/// Is arc length `s` along a dashed outline on a dash?
fn on_dash(s: f64, dash: Option<(f64, f64)>) -> bool {
    match dash {
        None => true,
        Some((on, off)) => s.rem_euclid(on + off) < on,
    }
}

struct Painter {
    font: FontRef<'static>,
}

impl Painter {
    fn new() -> Result<Self, RenderError> {
        Ok(Painter { font: FontRef::try_from_slice(FONT).map_err(|_| RenderError::Font)? })
    }

    fn shape(&self, cv: &mut Canvas, s: &Shape) {
        match s {
            Shape::Rect { x, y, w, h, fill, stroke } => {
                if let Some(c) = fill {
                    let (x0, y0, x1, y1) = (*x, *y, x + w, y + h);
                    cv.cover((x0, y0, x1, y1), *c, 1.0, |px, py| {
                        let cx = ((px + 0.5).min(x1) - (px - 0.5).max(x0)).clamp(0.0, 1.0);
                        let cy = ((py + 0.5).min(y1) - (py - 0.5).max(y0)).clamp(0.0, 1.0);
                        cx * cy
                    });
                }
                if let Some(st) = stroke {
                    let corners = [(*x, *y), (x + w, *y), (x + w, y + h), (*x, y + h), (*x, *y)];
                    for p in corners.windows(2) {
                        self.line(cv, p[0], p[1], st);
                    }
                }
            }
            Shape::Circle { cx, cy, r, fill, stroke } => {
                let (cx, cy, r) = (*cx, *cy, *r);
                if let Some((c, a)) = fill {
                    cv.cover((cx - r, cy - r, cx + r, cy + r), *c, *a, |px, py| edge(r - (px - cx).hypot(py - cy)));
                }
                if let Some(st) = stroke {
                    let hw = st.width / 2.0;
                    let out = r + hw;
                    cv.cover((cx - out, cy - out, cx + out, cy + out), st.color, st.opacity, |px, py| {
                        let (dx, dy) = (px - cx, py - cy);
                        // SVG dashes a circle from its 3 o'clock point, clockwise on screen.
                        let s = dy.atan2(dx).rem_euclid(std::f64::consts::TAU) * r;
                        if on_dash(s, st.dash) {
                            edge(hw - (dx.hypot(dy) - r).abs())
                        } else {
                            0.0
                        }
                    });
                }
            }
            Shape::Line { x1, y1, x2, y2, stroke } => self.line(cv, (*x1, *y1), (*x2, *y2), stroke),
            Shape::Text { x, y, text, size, color, anchor, bold: _, centred } => {
                self.text(cv, (*x, *y), text, *size, *color, *anchor, *centred)
            }
        }
    }

    /// A segment with round caps (solid only: no dashed line is drawn).
    fn line(&self, cv: &mut Canvas, a: (f64, f64), b: (f64, f64), st: &Stroke) {
        let hw = st.width / 2.0;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = dx * dx + dy * dy;
        let bbox = (a.0.min(b.0) - hw, a.1.min(b.1) - hw, a.0.max(b.0) + hw, a.1.max(b.1) + hw);
        cv.cover(bbox, st.color, st.opacity, |px, py| {
            let t = if len2 > 0.0 { (((px - a.0) * dx + (py - a.1) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let (qx, qy) = (a.0 + t * dx, a.1 + t * dy);
            edge(hw - (px - qx).hypot(py - qy))
        });
    }

    /// Text of `size` px per em, placed as the SVG places it (baseline, or centre at 0.36 em
    /// above the baseline; anchored at its start, middle or end).
    #[allow(clippy::too_many_arguments)]
    fn text(&self, cv: &mut Canvas, at: (f64, f64), text: &str, size: f64, c: Rgb, anchor: Anchor, centred: bool) {
        let upem = self.font.units_per_em().unwrap_or(2048.0);
        let scale = PxScale::from((size as f32) * self.font.height_unscaled() / upem);
        let sf = self.font.as_scaled(scale);
        let mut width = 0.0f32;
        let mut prev = None;
        for ch in text.chars() {
            let id = sf.glyph_id(ch);
            if let Some(p) = prev {
                width += sf.kern(p, id);
            }
            width += sf.h_advance(id);
            prev = Some(id);
        }
        let x0 = match anchor {
            Anchor::Start => at.0 as f32,
            Anchor::Middle => at.0 as f32 - width / 2.0,
            Anchor::End => at.0 as f32 - width,
        };
        let base = if centred { at.1 + 0.36 * size } else { at.1 } as f32;
        let (mut pen, mut prev) = (x0, None);
        for ch in text.chars() {
            let id = sf.glyph_id(ch);
            if let Some(p) = prev {
                pen += sf.kern(p, id);
            }
            let glyph = id.with_scale_and_position(scale, point(pen, base));
            if let Some(g) = self.font.outline_glyph(glyph) {
                let bb = g.px_bounds();
                g.draw(|gx, gy, k| {
                    let (x, y) = (bb.min.x as i64 + gx as i64, bb.min.y as i64 + gy as i64);
                    if x >= 0 && y >= 0 {
                        cv.blend(x as usize, y as usize, c, k);
                    }
                });
            }
            pen += sf.h_advance(id);
            prev = Some(id);
        }
    }
}

/// Every frame of the episode as RGB bytes (`width * height * 3` each, before the GIF's
/// palette), with the canvas size.
pub fn render_frames_rgb(ep: &Episode, style: &Style) -> Result<(u32, u32, Vec<Vec<u8>>), RenderError> {
    ep.validate()?;
    style.validate()?;
    paint(&scene::build(ep, style))
}

/// The episode's last frame alone as RGB bytes (`width * height * 3`), with the canvas size:
/// the last picture of [`render_frames_rgb`], painting only it. A viewer that shows an episode
/// step by step calls this after every step, at the cost of one frame instead of all so far.
pub fn render_last_frame_rgb(ep: &Episode, style: &Style) -> Result<(u32, u32, Vec<u8>), RenderError> {
    ep.validate()?;
    style.validate()?;
    let sc = scene::build(ep, style);
    let painter = Painter::new()?;
    let last = sc.frames.len() - 1;
    let mut cv = Canvas::new(sc.width as usize, sc.height as usize);
    let trails = sc.trails.iter().filter(|(from, _)| *from <= last).map(|(_, s)| s);
    for s in sc.statics.iter().chain(trails).chain(&sc.frames[last]).chain(&sc.overlay) {
        painter.shape(&mut cv, s);
    }
    Ok((sc.width, sc.height, cv.to_rgb8()))
}

fn paint(sc: &scene::Scene) -> Result<(u32, u32, Vec<Vec<u8>>), RenderError> {
    let painter = Painter::new()?;
    let mut base = Canvas::new(sc.width as usize, sc.height as usize);
    for s in &sc.statics {
        painter.shape(&mut base, s);
    }
    let mut trails = sc.trails.iter().peekable();
    let mut out = Vec::with_capacity(sc.frames.len());
    for (k, shapes) in sc.frames.iter().enumerate() {
        // Trails accumulate on the base: segment k is painted before frame k and stays.
        while let Some((_, s)) = trails.next_if(|(from, _)| *from <= k) {
            painter.shape(&mut base, s);
        }
        let mut cv = base.clone();
        for s in shapes.iter().chain(&sc.overlay) {
            painter.shape(&mut cv, s);
        }
        out.push(cv.to_rgb8());
    }
    Ok((sc.width, sc.height, out))
}

/// The colours the GIF must show exactly: every opaque colour of the scene (agent colours, the
/// collision red, text, arena) and each translucent agent fill over the arena. A plain NeuQuant
/// palette trained on whole frames drops the rare ones (the red outline became orange).
fn reserved_colors(sc: &scene::Scene) -> Vec<[u8; 3]> {
    let arena = Rgb(0xfb, 0xfb, 0xfb);
    let mut out = Vec::new();
    let mut add = |c: Rgb, a: f64| {
        let mix = |v: u8, b: u8| (b as f64 + (v as f64 - b as f64) * a).round() as u8;
        out.push([mix(c.0, arena.0), mix(c.1, arena.1), mix(c.2, arena.2)]);
    };
    let shapes = sc.statics.iter().chain(sc.trails.iter().map(|(_, s)| s)).chain(sc.frames.iter().flatten());
    for s in shapes.chain(&sc.overlay) {
        match s {
            Shape::Rect { fill, stroke, .. } => {
                fill.iter().for_each(|&c| add(c, 1.0));
                stroke.iter().for_each(|st| add(st.color, st.opacity));
            }
            Shape::Circle { fill, stroke, .. } => {
                fill.iter().for_each(|&(c, a)| add(c, a));
                stroke.iter().for_each(|st| add(st.color, st.opacity));
            }
            Shape::Line { stroke, .. } => add(stroke.color, stroke.opacity),
            Shape::Text { color, .. } => add(*color, 1.0),
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// A global palette (reserved colours, then NeuQuant's for the blends, then one transparent
/// entry) and the nearest-colour map onto it.
struct Quantizer {
    palette: Vec<[u8; 3]>,
    cache: std::collections::HashMap<[u8; 3], u8>,
}

impl Quantizer {
    fn new(reserved: Vec<[u8; 3]>, frames: &[Vec<u8>]) -> Self {
        let mut palette: Vec<[u8; 3]> = reserved.into_iter().take(128).collect();
        let learned = 255 - palette.len();
        let rgba: Vec<u8> =
            frames.iter().flat_map(|f| f.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255])).collect();
        let nq = color_quant::NeuQuant::new(QUANTIZE_SPEED, learned, &rgba);
        palette.extend(nq.color_map_rgb().chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        Quantizer { palette, cache: std::collections::HashMap::new() }
    }

    /// The palette index of the transparent entry (after every colour).
    fn transparent(&self) -> u8 {
        self.palette.len() as u8
    }

    fn index(&mut self, p: [u8; 3]) -> u8 {
        let palette = &self.palette;
        *self.cache.entry(p).or_insert_with(|| {
            let d = |c: &[u8; 3]| (0..3).map(|k| (c[k] as i32 - p[k] as i32).pow(2)).sum::<i32>();
            // `min_by_key` keeps the first of equals: ties go to the lower index.
            palette.iter().enumerate().min_by_key(|(_, c)| d(c)).map_or(0, |(i, _)| i as u8)
        })
    }

    fn rgb_palette(&self) -> Vec<u8> {
        let mut v: Vec<u8> = self.palette.iter().flatten().copied().collect();
        v.extend([0, 0, 0]);
        v
    }
}

/// The episode as a looping GIF in memory: one frame per step at `style.step_seconds` (rounded
/// to 1/100 s), the last held `end_pause_seconds` longer. One global palette; each frame after
/// the first stores only the rectangle that changed, unchanged pixels transparent. Same
/// episode and style, same bytes.
pub fn encode_gif(ep: &Episode, style: &Style) -> Result<Vec<u8>, RenderError> {
    ep.validate()?;
    style.validate()?;
    let sc = scene::build(ep, style);
    let (w, h, frames) = paint(&sc)?;
    let mut q = Quantizer::new(reserved_colors(&sc), &frames);
    let (wu, hu) = (w as usize, h as usize);
    let delay = ((style.step_seconds * 100.0).round() as u16).max(1);
    let pause = (style.end_pause_seconds * 100.0).round() as u16;
    let clear = q.transparent();
    let mut bytes = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut bytes, w as u16, h as u16, &q.rgb_palette())?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        let mut shown: Vec<u8> = Vec::new();
        let last = frames.len() - 1;
        for (k, rgb) in frames.iter().enumerate() {
            let idx: Vec<u8> = rgb.chunks_exact(3).map(|p| q.index([p[0], p[1], p[2]])).collect();
            let mut f = gif::Frame {
                delay: if k == last { delay.saturating_add(pause) } else { delay },
                dispose: gif::DisposalMethod::Keep,
                ..gif::Frame::default()
            };
            if k == 0 {
                f.width = w as u16;
                f.height = h as u16;
                f.buffer = std::borrow::Cow::Owned(idx.clone());
            } else {
                // The rectangle of changed pixels (1x1 when nothing changed).
                let (mut x0, mut y0, mut x1, mut y1) = (wu, hu, 0, 0);
                for y in 0..hu {
                    for x in 0..wu {
                        if idx[y * wu + x] != shown[y * wu + x] {
                            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                        }
                    }
                }
                if x0 >= x1 {
                    (x0, y0, x1, y1) = (0, 0, 1, 1);
                }
                let mut buf = Vec::with_capacity((x1 - x0) * (y1 - y0));
                for y in y0..y1 {
                    for x in x0..x1 {
                        let i = y * wu + x;
                        buf.push(if idx[i] == shown[i] { clear } else { idx[i] });
                    }
                }
                (f.left, f.top, f.width, f.height) = (x0 as u16, y0 as u16, (x1 - x0) as u16, (y1 - y0) as u16);
                f.transparent = Some(clear);
                f.buffer = std::borrow::Cow::Owned(buf);
            }
            enc.write_frame(&f)?;
            shown = idx;
        }
    }
    Ok(bytes)
}

/// Write the GIF of [`encode_gif`] to `path` as a [`chrono_files::OutputFile`]: whole or
/// untouched, no temp file left on any error, a FIFO or `/dev/stdout` written through.
pub fn render_gif(ep: &Episode, style: &Style, path: &Path) -> Result<(), RenderError> {
    let bytes = encode_gif(ep, style)?;
    chrono_files::write(path, &bytes).map_err(RenderError::Write)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::COLLISION;
    use crate::testutil::{scripted, state, still};

    /// left, top, width, height, delay of a GIF frame.
    type FrameBox = (u16, u16, u16, u16, u16);

    fn decode(bytes: &[u8]) -> (u16, u16, Vec<FrameBox>) {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut d = opts.read_info(bytes).unwrap();
        let (w, h) = (d.width(), d.height());
        let mut frames = Vec::new();
        while let Some(f) = d.read_next_frame().unwrap() {
            frames.push((f.left, f.top, f.width, f.height, f.delay));
        }
        (w, h, frames)
    }

    #[test]
    fn gif_has_a_frame_per_step_and_holds_the_last() {
        let ep = scripted(3, 2, 4);
        let bytes = encode_gif(&ep, &Style::default()).unwrap();
        let (w, h, frames) = decode(&bytes);
        assert_eq!((w, h), (480, 480 + 72 + 36));
        assert_eq!(frames.len(), 26);
        assert_eq!(frames[0], (0, 0, w, h, 20), "the first frame is whole");
        assert!(frames[1..25].iter().all(|f| f.4 == 20), "0.2 s per step");
        assert_eq!(frames[25].4, 120, "the last step is held 1 s longer");
        assert!(frames[1..].iter().all(|f| f.0 + f.2 <= w && f.1 + f.3 <= h));
        assert_eq!(bytes, encode_gif(&ep, &Style::default()).unwrap(), "same episode, same bytes");
    }

    #[test]
    fn a_collision_is_red_in_the_gif() {
        let style = Style::default();
        let red_near = |ep: &Episode| {
            let (w, _, frames) = render_frames_rgb(ep, &style).unwrap();
            let bytes = encode_gif(ep, &style).unwrap();
            // Decoded, the red outline survives the palette.
            let mut opts = gif::DecodeOptions::new();
            opts.set_color_output(gif::ColorOutput::RGBA);
            let mut d = opts.read_info(&bytes[..]).unwrap();
            let f = d.read_next_frame().unwrap().unwrap();
            let (w, s) = (w as usize, scene::build(ep, &style));
            // Sample the outline of agent 0 at its left-most point.
            let Shape::Circle { cx, cy, r, .. } = s.frames[0][0] else { panic!("agent disc first") };
            let (x, y) = ((cx - r).round() as usize, cy.round() as usize);
            let rgb = &frames[0][3 * (y * w + x)..3 * (y * w + x) + 3];
            let gif = &f.buffer[4 * (y * w + x)..4 * (y * w + x) + 3];
            let near =
                |p: &[u8]| p.iter().zip([COLLISION.0, COLLISION.1, COLLISION.2]).all(|(&a, b)| a.abs_diff(b) < 24);
            (near(rgb), near(gif))
        };
        assert_eq!(red_near(&still(state([(0.0, 0.0), (0.2, 0.0), (0.7, 0.7)]))), (true, true));
        assert_eq!(red_near(&still(state([(0.0, 0.0), (0.4, 0.0), (0.7, 0.7)]))), (false, false));
    }

    #[test]
    fn the_last_frame_alone_is_the_last_of_all_frames() {
        let full = scripted(3, 4, 2);
        let style = Style::default();
        for len in [1, 2, 13, full.frames.len()] {
            let mut ep = full.clone();
            ep.frames.truncate(len);
            let (w, h, all) = render_frames_rgb(&ep, &style).unwrap();
            assert_eq!(render_last_frame_rgb(&ep, &style).unwrap(), (w, h, all[len - 1].clone()), "{len} frames");
        }
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let mut ep = still(state([(0.0, 0.0), (0.5, 0.0), (0.9, 0.9)]));
        let bad = Style { size: 10, ..Style::default() };
        assert_eq!(encode_gif(&ep, &bad).unwrap_err().to_string(), "style.size = 10: must be between 160 and 2000 px");
        ep.frames[0].state.lx[1] = f64::INFINITY;
        assert!(matches!(encode_gif(&ep, &Style::default()), Err(RenderError::NonFinite { frame: 0, .. })));
        let dir = std::env::temp_dir().join(format!("chrono-render-{}", std::process::id()));
        let out = dir.join("missing-dir").join("x.gif");
        ep.frames[0].state.lx[1] = 0.0;
        assert!(matches!(render_gif(&ep, &Style::default(), &out), Err(RenderError::Write(_))));
        assert!(!out.exists());
    }
}
