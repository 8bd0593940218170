//! The animated SVG: one self-contained file, SMIL `<animate>` with discrete key times, looping.
//!
//! Without animation (a still renderer, a thumbnail) it shows the last frame: every frame group
//! is `visibility="hidden"` but the last, every trail segment is visible; the animation
//! overrides these from time 0, so a browser starts at frame 0.
use std::fmt::Write;

use crate::episode::{order_text, Episode};
use crate::scene::{self, Anchor, Scene, Shape, Stroke};
use crate::style::Style;

/// Font stack of every text: generic families only, nothing is fetched.
const FONTS: &str = "DejaVu Sans, Verdana, Arial, Helvetica, sans-serif";

/// The episode as an animated SVG document. The same episode and style give the same bytes.
/// Validate the episode first ([`Episode::validate`]); a non-finite coordinate is written as 0.
pub fn render_svg(ep: &Episode, style: &Style) -> String {
    let sc = scene::build(ep, style);
    let mut out = String::with_capacity(64 * 1024);
    let (w, h) = (sc.width, sc.height);
    let _ = writeln!(out, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{FONTS}">"#
    );
    let title = if ep.title.is_empty() { "chrono episode".to_string() } else { ep.title.clone() };
    let _ = writeln!(out, "<title>{}</title>", escape(&title));
    let _ = writeln!(
        out,
        "<desc>{} agents, order {}, {} frames at {} s per step. Each landmark carries its agent's number and \
         colour; a red outline marks an agent overlapping another, a dashed ring an agent closer to its landmark \
         than its precedent is to its own.</desc>",
        ep.n_agents(),
        order_text(&ep.task),
        sc.frames.len(),
        fmt(sc.step_seconds)
    );
    let timing = Timing::new(&sc);
    out.push_str("<g id=\"world\">\n");
    for s in &sc.statics {
        shape(&mut out, s, "");
    }
    out.push_str("</g>\n<g id=\"trails\" stroke-linecap=\"round\">\n");
    for (k, s) in &sc.trails {
        shape(&mut out, s, &timing.from(*k));
    }
    out.push_str("</g>\n");
    let last = sc.frames.len().saturating_sub(1);
    for (k, shapes) in sc.frames.iter().enumerate() {
        let vis = if k == last { "visible" } else { "hidden" };
        let _ = writeln!(out, r#"<g id="frame-{k}" class="frame" visibility="{vis}">{}"#, timing.only(k));
        for s in shapes {
            shape(&mut out, s, "");
        }
        out.push_str("</g>\n");
    }
    out.push_str("<g id=\"landmarks\">\n");
    for s in &sc.overlay {
        shape(&mut out, s, "");
    }
    out.push_str("</g>\n</svg>\n");
    out
}

/// Key times of the loop: frame k starts at `k * step / dur`.
struct Timing {
    frames: usize,
    step: f64,
    dur: f64,
}

impl Timing {
    fn new(sc: &Scene) -> Self {
        let frames = sc.frames.len();
        Timing { frames, step: sc.step_seconds, dur: frames as f64 * sc.step_seconds + sc.end_pause_seconds }
    }

    fn key(&self, k: usize) -> String {
        format!("{:.6}", k as f64 * self.step / self.dur)
    }

    fn animate(&self, values: &str, keys: &str) -> String {
        if self.frames < 2 {
            return String::new();
        }
        format!(
            r#"<animate attributeName="visibility" values="{values}" keyTimes="{keys}" dur="{}s" calcMode="discrete" repeatCount="indefinite"/>"#,
            fmt(self.dur)
        )
    }

    /// Visible in frame `k` only.
    fn only(&self, k: usize) -> String {
        if k == 0 {
            self.animate("visible;hidden", &format!("0;{}", self.key(1)))
        } else if k + 1 == self.frames {
            self.animate("hidden;visible", &format!("0;{}", self.key(k)))
        } else {
            self.animate("hidden;visible;hidden", &format!("0;{};{}", self.key(k), self.key(k + 1)))
        }
    }

    /// Visible from frame `k` on.
    fn from(&self, k: usize) -> String {
        if k == 0 {
            String::new()
        } else {
            self.animate("hidden;visible", &format!("0;{}", self.key(k)))
        }
    }
}

/// A number with at most 2 decimals and no trailing zeros ("12.5", "3"); non-finite as "0".
fn fmt(v: f64) -> String {
    if !v.is_finite() {
        return "0".into();
    }
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" || s.is_empty() {
        "0".into()
    } else {
        s.to_string()
    }
}

fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            c if (c as u32) < 0x20 && c != '\t' => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

fn stroke_attrs(s: &Option<Stroke>) -> String {
    match s {
        None => String::new(),
        Some(s) => {
            let mut a = format!(r#" stroke="{}" stroke-width="{}""#, s.color.hex(), fmt(s.width));
            if s.opacity < 1.0 {
                let _ = write!(a, r#" stroke-opacity="{}""#, fmt(s.opacity));
            }
            if let Some((on, off)) = s.dash {
                let _ = write!(a, r#" stroke-dasharray="{} {}""#, fmt(on), fmt(off));
            }
            a
        }
    }
}

/// Write one shape; `anim` (an `<animate>` element or empty) goes inside it.
fn shape(out: &mut String, s: &Shape, anim: &str) {
    let body = |out: &mut String, open: String| {
        if anim.is_empty() {
            let _ = writeln!(out, "{open}/>");
        } else {
            let tag = open.split_whitespace().next().unwrap_or("<g").trim_start_matches('<').to_string();
            let _ = writeln!(out, "{open}>{anim}</{tag}>");
        }
    };
    match s {
        Shape::Rect { x, y, w, h, fill, stroke } => {
            let fill = fill.map_or("none".to_string(), |c| c.hex());
            let open = format!(
                r#"<rect x="{}" y="{}" width="{}" height="{}" fill="{fill}"{}"#,
                fmt(*x),
                fmt(*y),
                fmt(*w),
                fmt(*h),
                stroke_attrs(stroke)
            );
            body(out, open);
        }
        Shape::Circle { cx, cy, r, fill, stroke } => {
            let fill = match fill {
                None => r#" fill="none""#.to_string(),
                Some((c, a)) if *a < 1.0 => format!(r#" fill="{}" fill-opacity="{}""#, c.hex(), fmt(*a)),
                Some((c, _)) => format!(r#" fill="{}""#, c.hex()),
            };
            let open =
                format!(r#"<circle cx="{}" cy="{}" r="{}"{fill}{}"#, fmt(*cx), fmt(*cy), fmt(*r), stroke_attrs(stroke));
            body(out, open);
        }
        Shape::Line { x1, y1, x2, y2, stroke } => {
            let open = format!(
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}"{}"#,
                fmt(*x1),
                fmt(*y1),
                fmt(*x2),
                fmt(*y2),
                stroke_attrs(&Some(*stroke))
            );
            body(out, open);
        }
        Shape::Text { x, y, text, size, color, anchor, bold, centred } => {
            let anchor = match anchor {
                Anchor::Start => "",
                Anchor::Middle => r#" text-anchor="middle""#,
                Anchor::End => r#" text-anchor="end""#,
            };
            let weight = if *bold { r#" font-weight="bold""# } else { "" };
            // A centred text's baseline sits 0.36 em below the centre (DejaVu Sans x-height / 2
            // plus a little); written as a baseline so every renderer places it alike.
            let y = if *centred { y + 0.36 * size } else { *y };
            let _ = writeln!(
                out,
                r#"<text x="{}" y="{}" font-size="{}" fill="{}"{anchor}{weight}>{}{anim}</text>"#,
                fmt(*x),
                fmt(y),
                fmt(*size),
                color.hex(),
                escape(text)
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::COLLISION;
    use crate::testutil::{scripted, state, still};

    /// A tiny well-formedness check: every tag closes in order, attributes are quoted, and
    /// there is one root `<svg>`. Returns the element names in document order.
    fn check_xml(doc: &str) -> Vec<String> {
        let body = doc.strip_prefix(r#"<?xml version="1.0" encoding="UTF-8"?>"#).expect("XML declaration").trim();
        let (mut stack, mut names) = (Vec::<String>::new(), Vec::new());
        let mut rest = body;
        while let Some(open) = rest.find('<') {
            let text = &rest[..open];
            assert!(!text.contains('>') && !text.contains('&') || text.contains("&amp;") || text.contains("&lt;"));
            let close = rest[open..].find('>').expect("unclosed tag") + open;
            let tag = &rest[open + 1..close];
            assert!(!tag.contains('<'), "'<' inside a tag: {tag}");
            assert_eq!(tag.matches('"').count() % 2, 0, "unbalanced quotes: {tag}");
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
            } else {
                let name = tag.split_whitespace().next().unwrap().trim_end_matches('/').to_string();
                if stack.is_empty() {
                    assert!(names.is_empty() && name == "svg", "one root <svg>, got <{name}>");
                }
                names.push(name.clone());
                if !tag.ends_with('/') {
                    stack.push(name);
                }
            }
            rest = &rest[close + 1..];
        }
        assert!(stack.is_empty(), "unclosed: {stack:?}");
        assert!(rest.trim().is_empty());
        names
    }

    /// The text of group `id` (from its start tag to its `</g>`; groups do not nest here).
    fn group<'a>(doc: &'a str, id: &str) -> &'a str {
        let start = doc.find(&format!(r#"<g id="{id}""#)).unwrap_or_else(|| panic!("no group {id}"));
        let end = doc[start..].find("</g>").unwrap() + start;
        &doc[start..end]
    }

    #[test]
    fn svg_is_well_formed_with_every_agent_landmark_and_frame() {
        for n in [3, 5] {
            let ep = scripted(n, 1, 2);
            let doc = render_svg(&ep, &Style::default());
            let names = check_xml(&doc);
            assert!(!doc.contains("href") && !doc.contains("url(") && !doc.contains("@import"), "self-contained");
            assert_eq!(doc.matches(r#"class="frame""#).count(), 26, "one group per frame: reset + 25 steps");
            assert_eq!(names.iter().filter(|t| *t == "animate").count(), 26 + 25 * n, "frames + trail segments");
            for k in 0..26 {
                let g = group(&doc, &format!("frame-{k}"));
                assert_eq!(g.matches(r#"fill-opacity="0.45""#).count(), n, "frame {k}: {n} agents");
                assert!(g.contains(&format!("step {k}/25")), "frame {k} shows its step");
                assert!(g.contains("team return"), "frame {k} shows the return");
                let vis = if k == 25 { "visible" } else { "hidden" };
                assert!(g.contains(&format!(r#"class="frame" visibility="{vis}""#)), "still shows the last frame");
            }
            let land = group(&doc, "landmarks");
            assert_eq!(land.matches("<circle").count(), n);
            let order = ep.task.order();
            for &agent in &order {
                let color = Style::default().palette[agent].hex();
                // The disc of agent `agent`'s landmark is in its colour and holds its number.
                let at = land.find(&format!(r#"fill="{color}""#)).expect("landmark in its agent's colour");
                let label = format!(">{agent}</text>");
                let next = land[at..].find(&label).expect("numbered");
                assert!(!land[at..at + next].contains("</text>"), "number {agent} right after its disc");
            }
            assert!(doc.contains(&format!("order {},", order_text(&ep.task))), "the description's order");
        }
    }

    #[test]
    fn a_collision_is_outlined_in_red_and_only_then() {
        let red = format!(r#"stroke="{}""#, COLLISION.hex());
        let doc = render_svg(&still(state([(0.0, 0.0), (0.2, 0.0), (0.7, 0.7)])), &Style::default());
        check_xml(&doc);
        let g = group(&doc, "frame-0");
        assert_eq!(g.matches(&red).count(), 2, "both overlapping agents outlined");
        assert!(g.contains("2 agents colliding"));
        let doc = render_svg(&still(state([(0.0, 0.0), (0.31, 0.0), (0.7, 0.7)])), &Style::default());
        assert_eq!(group(&doc, "frame-0").matches(&red).count(), 0, "0.31 m apart: no collision");
    }

    #[test]
    fn an_agent_ahead_of_its_precedent_gets_a_dashed_ring() {
        let doc = render_svg(&still(state([(0.8, 0.8), (0.0, -0.8), (0.8, -0.2)])), &Style::default());
        let g = group(&doc, "frame-0");
        assert_eq!(g.matches("stroke-dasharray").count(), 1);
        assert!(g.contains("1 agent out of order, penalty 2.26"), "{g}");
    }

    #[test]
    fn same_episode_same_bytes() {
        let a = render_svg(&scripted(4, 3, 9), &Style::default());
        assert_eq!(a, render_svg(&scripted(4, 3, 9), &Style::default()));
        assert_ne!(a, render_svg(&scripted(4, 3, 10), &Style::default()));
    }

    #[test]
    fn titles_are_escaped_and_the_view_widens_for_strays() {
        let mut ep = still(state([(0.0, 0.0), (0.5, 0.0), (1.9, -0.3)]));
        ep.title = "a <b> & \"c\"".into();
        let doc = render_svg(&ep, &Style::default());
        check_xml(&doc);
        assert!(doc.contains("a &lt;b&gt; &amp; &quot;c&quot;"));
        // An agent at x = 1.9 widens the view to 2.25 m: the arena is then 2/4.5 of the width.
        let side = Style::default().size as f64 - 28.0;
        let arena = format!(r#"width="{}""#, fmt(side * 2.0 / 4.5));
        assert!(doc.contains(&arena), "{arena}");
    }

    #[test]
    fn keytimes_are_increasing_and_the_loop_holds_the_last_frame() {
        let doc = render_svg(&scripted(3, 0, 1), &Style::default());
        assert!(doc.contains(r#"dur="6.2s""#), "26 x 0.2 s + 1 s pause");
        for part in doc.split(r#"keyTimes=""#).skip(1) {
            let keys: Vec<f64> = part[..part.find('"').unwrap()].split(';').map(|k| k.parse().unwrap()).collect();
            assert_eq!(keys[0], 0.0);
            assert!(keys.windows(2).all(|w| w[0] < w[1]) && keys.iter().all(|&k| k < 1.0), "{keys:?}");
        }
    }
}
