//! Pictures of episodes: the hand (palm, links, pads, tendons, actuator spools) and the object at
//! chosen steps, drawn from the ground-truth channels a simulated dataset stores (object pose,
//! joint angles, tendon tensions) and the simulator's geometry, with the actuator signals of
//! each step written under its frame and plotted over the whole episode below the strip.
//!
//! The finger links are placed by forward kinematics from the fixed proximal joints and the
//! stored joint angles (the chain of `hand`), so no body pose needs storing. The object's outline
//! comes from its [`ObjectSpec`] (looked up by the episode's label in the built-in catalogues, or
//! given, e.g. from a JSON file); without one the object is drawn as a marker at its pose.
//!
//! ```no_run
//! use proprio_sim::render::{frame_steps, render_episode, EpisodeView};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let ds = proprio_data::io::read_parquet("sim.parquet".as_ref(), &Default::default())?;
//! let view = EpisodeView::from_dataset(&ds, 0, None)?;
//! let cfg = proprio_sim::SimConfig::default();
//! render_episode(&cfg, &view, &frame_steps(view.states.len(), 6), "episode.png".as_ref())?;
//! # Ok(()) }
//! ```

use std::path::Path;

use proprio_data::Dataset;
use proprio_plot::plotters::coord::Shift;
use proprio_plot::plotters::prelude::*;
use proprio_plot::plotters::style::text_anchor::{HPos, Pos, VPos};
use proprio_plot::{color, Figure, FAMILY};

use crate::config::SimConfig;
use crate::episode::SimEpisode;
use crate::objects::{select_objects, ObjectSpec};
use crate::SimError;

/// What a frame shows of one recorded state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateView {
    /// Step number within the episode (0 = the first recorded state).
    pub step: usize,
    /// Object pose (x, y in m, yaw in rad).
    pub object_pose: [f64; 3],
    /// Flexion angles (rad) of the proximal and distal joints of fingers 1 and 2.
    pub q: [[f64; 2]; 2],
    /// Tendon tensions (N); NaN where the data has none.
    pub tension: [f64; 2],
    /// Actuator signals as recorded (rad, N·m, rad per step); NaN where the data has none.
    pub angle: [f64; 2],
    pub torque: [f64; 2],
    pub action: [f64; 2],
}

/// An episode prepared for drawing.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeView {
    pub id: String,
    pub label: String,
    /// `steps` or `drop`, when the data says.
    pub end_reason: Option<String>,
    /// The object's outline; `None` draws a marker at the object's pose.
    pub object: Option<ObjectSpec>,
    pub states: Vec<StateView>,
}

/// The truth channels a picture needs (pose and joint angles), in the order of
/// [`StateView`]'s fields: the first seven that the simulator writes.
const TRUTH: &[&str] = crate::generate::TRUTH_CHANNELS.split_at(7).0;
const OPTIONAL: [&str; 8] = [
    "tendon_tension_1",
    "tendon_tension_2",
    "angle_1",
    "angle_2",
    "torque_1",
    "torque_2",
    "action_1",
    "action_2",
];

fn view_from_rows(
    id: String,
    label: String,
    end_reason: Option<String>,
    object: Option<ObjectSpec>,
    n: usize,
    value: impl Fn(usize, usize) -> f64,
) -> EpisodeView {
    let states = (0..n)
        .map(|t| {
            let v = |c: usize| value(t, c);
            StateView {
                step: t,
                object_pose: [v(0), v(1), v(2)],
                q: [[v(3), v(4)], [v(5), v(6)]],
                tension: [v(7), v(8)],
                angle: [v(9), v(10)],
                torque: [v(11), v(12)],
                action: [v(13), v(14)],
            }
        })
        .collect();
    EpisodeView {
        id,
        label,
        end_reason,
        object,
        states,
    }
}

impl EpisodeView {
    /// Episode `index` of a dataset with the simulator's truth channels (see
    /// [`crate::channels`]). `object` overrides the outline; by default it is the built-in
    /// object named by the episode's label, if there is one.
    pub fn from_dataset(
        ds: &Dataset,
        index: usize,
        object: Option<ObjectSpec>,
    ) -> Result<EpisodeView, SimError> {
        let ep = ds.episodes.get(index).ok_or_else(|| {
            SimError::Render(format!(
                "episode {index} out of range ({} episodes)",
                ds.len()
            ))
        })?;
        let mut cols = Vec::new();
        for name in TRUTH {
            cols.push(Some(ds.channel_index(name).ok_or_else(|| {
                SimError::Render(format!(
                    "the data has no `{name}` channel: only simulated datasets (proprio simulate) \
                     carry the ground truth a picture needs"
                ))
            })?));
        }
        for name in OPTIONAL {
            cols.push(ds.channel_index(name));
        }
        let object = object.or_else(|| builtin_object(&ep.label));
        let nc = ep.n_channels;
        Ok(view_from_rows(
            ep.id.clone(),
            ep.label.clone(),
            ep.get("end_reason").map(str::to_string),
            object,
            ep.len(),
            |t, k| cols[k].map_or(f64::NAN, |c| ep.values[t * nc + c]),
        ))
    }

    /// A simulated episode as [`crate::episode::run_episode`] returns it.
    pub fn from_sim(
        ep: &SimEpisode,
        id: impl Into<String>,
        object: Option<ObjectSpec>,
    ) -> EpisodeView {
        // SimEpisode rows follow `channels()`: 6 signals, then object pose, joints, tensions.
        const ORDER: [usize; 15] = [6, 7, 8, 9, 10, 11, 12, 13, 14, 0, 1, 2, 3, 4, 5];
        let label = object.as_ref().map(|o| o.name.clone()).unwrap_or_default();
        view_from_rows(
            id.into(),
            label,
            Some(ep.end_reason.as_str().to_string()),
            object,
            ep.len(),
            |t, k| ep.state(t)[ORDER[k]],
        )
    }
}

/// The built-in object of that name, if any.
pub fn builtin_object(name: &str) -> Option<ObjectSpec> {
    if name == "ellipse" {
        // `ellipse` names the paper's object; the OpenHand one is selected by `openhand`.
        return crate::objects::paper_objects()
            .into_iter()
            .find(|o| o.name == name);
    }
    select_objects(name).ok().and_then(|mut v| v.pop())
}

/// The index of the episode with this id, or, if `id` is a number and no id matches, that
/// index.
pub fn find_episode(ds: &Dataset, id: &str) -> Option<usize> {
    ds.episodes
        .iter()
        .position(|e| e.id == id)
        .or_else(|| id.parse::<usize>().ok().filter(|&i| i < ds.len()))
}

/// What to say when [`find_episode`] finds nothing: the id, how many episodes there are, and
/// one that exists.
pub fn no_episode(ds: &Dataset, id: &str) -> String {
    format!(
        "no episode `{id}` ({} episodes{})",
        ds.len(),
        ds.episodes
            .first()
            .map(|e| format!(", e.g. `{}`", e.id))
            .unwrap_or_default()
    )
}

/// `frames` steps evenly spaced over `n_states` states, the first and the last included.
pub fn frame_steps(n_states: usize, frames: usize) -> Vec<usize> {
    if n_states == 0 || frames == 0 {
        return Vec::new();
    }
    if frames == 1 || n_states == 1 {
        return vec![0];
    }
    let mut v: Vec<usize> = (0..frames)
        .map(|k| ((k * (n_states - 1)) as f64 / (frames - 1) as f64).round() as usize)
        .collect();
    v.dedup();
    v
}

// ----- geometry -----

type P = (f64, f64);

fn rot(a: f64, p: P) -> P {
    let (s, c) = a.sin_cos();
    (c * p.0 - s * p.1, s * p.0 + c * p.1)
}

fn add(a: P, b: P) -> P {
    (a.0 + b.0, a.1 + b.1)
}

/// A body frame: world = origin + R(angle)·local.
#[derive(Clone, Copy)]
struct Frame {
    origin: P,
    angle: f64,
}

impl Frame {
    fn at(&self, p: P) -> P {
        add(self.origin, rot(self.angle, p))
    }
}

/// The two link frames of finger `i` (0 or 1) at joint angles `q`.
fn finger_frames(cfg: &SimConfig, i: usize, q: [f64; 2]) -> (Frame, Frame) {
    let side = if i == 0 { 1.0 } else { -1.0 };
    let x0 = -side * cfg.hand.base_separation / 2.0;
    let prox = Frame {
        origin: (x0, 0.0),
        angle: side * q[0],
    };
    let dist = Frame {
        origin: prox.at((0.0, -cfg.finger.proximal_length)),
        angle: side * (q[0] + q[1]),
    };
    (prox, dist)
}

fn rect(frame: &Frame, cx: f64, cy: f64, hx: f64, hy: f64) -> Vec<P> {
    [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        .iter()
        .map(|&(x, y)| frame.at((cx + x, cy + y)))
        .collect()
}

/// Sutherland–Hodgman: the part of polygon `poly` inside the axis-aligned box.
fn clip(poly: &[(i32, i32)], x0: i32, y0: i32, x1: i32, y1: i32) -> Vec<(i32, i32)> {
    let mut out: Vec<(f64, f64)> = poly.iter().map(|&(x, y)| (x as f64, y as f64)).collect();
    let edges: [(usize, f64, bool); 4] = [
        (0, x0 as f64, true),
        (0, x1 as f64, false),
        (1, y0 as f64, true),
        (1, y1 as f64, false),
    ];
    for (axis, bound, keep_above) in edges {
        if out.is_empty() {
            break;
        }
        let inside = |p: &(f64, f64)| {
            let v = if axis == 0 { p.0 } else { p.1 };
            if keep_above {
                v >= bound
            } else {
                v <= bound
            }
        };
        let input = std::mem::take(&mut out);
        for k in 0..input.len() {
            let (a, b) = (input[k], input[(k + 1) % input.len()]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let (va, vb) = if axis == 0 { (a.0, b.0) } else { (a.1, b.1) };
                let t = (bound - va) / (vb - va);
                out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
            }
        }
    }
    out.into_iter()
        .map(|(x, y)| (x.round() as i32, y.round() as i32))
        .collect()
}

/// Maps the hand's plane (m) onto a pixel box, same scale on both axes.
struct View {
    scale: f64,
    centre: P,
    px_centre: (f64, f64),
    bounds: (i32, i32, i32, i32),
}

impl View {
    fn new(cfg: &SimConfig, w: u32, h: u32) -> View {
        let f = &cfg.finger;
        let reach = f.proximal_length + f.distal_length;
        let half_w =
            (cfg.hand.palm_width / 2.0).max(cfg.hand.base_separation / 2.0 + 0.45 * reach) + 0.006;
        let top = cfg.hand.palm_thickness + 0.004 + 0.026;
        let bottom = -reach - 0.025;
        let scale = (w as f64 / (2.0 * half_w)).min(h as f64 / (top - bottom));
        View {
            scale,
            centre: (0.0, (top + bottom) / 2.0),
            px_centre: (w as f64 / 2.0, h as f64 / 2.0),
            bounds: (0, 0, w as i32 - 1, h as i32 - 1),
        }
    }

    fn px(&self, p: P) -> (i32, i32) {
        (
            (self.px_centre.0 + (p.0 - self.centre.0) * self.scale).round() as i32,
            (self.px_centre.1 - (p.1 - self.centre.1) * self.scale).round() as i32,
        )
    }

    fn poly(&self, pts: &[P]) -> Vec<(i32, i32)> {
        let raw: Vec<(i32, i32)> = pts.iter().map(|&p| self.px(p)).collect();
        let (x0, y0, x1, y1) = self.bounds;
        clip(&raw, x0, y0, x1, y1)
    }

    fn inside(&self, p: (i32, i32)) -> bool {
        let (x0, y0, x1, y1) = self.bounds;
        p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1
    }
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

const LINK: RGBColor = RGBColor(214, 214, 210);
const LINK_EDGE: RGBColor = RGBColor(90, 90, 90);
const PAD: RGBColor = RGBColor(70, 70, 70);
const PALM: RGBColor = RGBColor(150, 150, 150);
const TENDON: RGBColor = RGBColor(200, 30, 30);

fn filled_poly<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    view: &View,
    pts: &[P],
    fill: RGBColor,
    edge: Option<RGBColor>,
) -> Result<(), String> {
    let px = view.poly(pts);
    if px.len() < 3 {
        return Ok(());
    }
    area.draw(&Polygon::new(px.clone(), fill.filled()))
        .map_err(err)?;
    if let Some(e) = edge {
        let mut closed = px;
        closed.push(closed[0]);
        area.draw(&PathElement::new(closed, e.stroke_width(1)))
            .map_err(err)?;
    }
    Ok(())
}

/// Draws the hand and the object of one state, fitted to `area` (palm at the top, gravity
/// pointing down the picture). `object` is the outline; `None` marks the object's pose.
pub fn draw_hand<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    cfg: &SimConfig,
    state: &StateView,
    object: Option<&ObjectSpec>,
) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let view = View::new(cfg, w, h);
    let f = &cfg.finger;
    let t = &cfg.tendon;
    // Palm and the actuator spools above it.
    let palm_y = cfg.hand.palm_thickness / 2.0 + 0.004;
    let palm = Frame {
        origin: (0.0, palm_y),
        angle: 0.0,
    };
    filled_poly(
        area,
        &view,
        &rect(
            &palm,
            0.0,
            0.0,
            cfg.hand.palm_width / 2.0,
            cfg.hand.palm_thickness / 2.0,
        ),
        PALM,
        Some(LINK_EDGE),
    )?;
    let spool_y = palm_y + cfg.hand.palm_thickness / 2.0 + t.spool_radius + 0.003;
    let max_tension = state
        .tension
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    for i in 0..2 {
        let side = if i == 0 { 1.0 } else { -1.0 };
        let x0 = -side * cfg.hand.base_separation / 2.0;
        let (prox, dist) = finger_frames(cfg, i, state.q[i]);
        let w2 = f.link_width / 2.0;
        filled_poly(
            area,
            &view,
            &rect(
                &prox,
                0.0,
                -f.proximal_length / 2.0,
                w2,
                f.proximal_length / 2.0,
            ),
            LINK,
            Some(LINK_EDGE),
        )?;
        filled_poly(
            area,
            &view,
            &rect(
                &dist,
                0.0,
                -f.distal_length / 2.0,
                w2,
                f.distal_length / 2.0,
            ),
            LINK,
            Some(LINK_EDGE),
        )?;
        filled_poly(
            area,
            &view,
            &rect(
                &dist,
                side * (w2 + f.pad_thickness / 2.0 - 0.0005),
                -f.distal_length * 0.55,
                f.pad_thickness / 2.0,
                0.4 * f.distal_length,
            ),
            PAD,
            None,
        )?;
        // Joints.
        for c in [prox.origin, dist.origin] {
            let p = view.px(c);
            if view.inside(p) {
                area.draw(&Circle::new(p, 3, LINK_EDGE.filled()))
                    .map_err(err)?;
            }
        }
        // Spool with a mark at its angle, and the tendon: spool, over the pulley of each joint
        // on the flexor side, to its anchor on the distal link; thicker and darker when taut.
        let spool = (x0, spool_y);
        let sp = view.px(spool);
        let rs = ((t.spool_radius * view.scale).round() as i32).max(3);
        area.draw(&Circle::new(sp, rs, PALM.mix(0.5).filled()))
            .map_err(err)?;
        area.draw(&Circle::new(sp, rs, LINK_EDGE.stroke_width(1)))
            .map_err(err)?;
        if state.angle[i].is_finite() {
            let a = side * state.angle[i];
            let tip = add(spool, rot(a, (0.0, t.spool_radius)));
            area.draw(&PathElement::new(
                vec![sp, view.px(tip)],
                LINK_EDGE.stroke_width(2),
            ))
            .map_err(err)?;
        }
        let tension = state.tension[i];
        let frac = if tension.is_finite() && max_tension > 0.0 {
            (tension / max_tension.max(1.0)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let slack = tension.is_finite() && tension <= 0.0;
        let style = if slack {
            TENDON.mix(0.35).stroke_width(1)
        } else {
            TENDON.stroke_width(1 + (2.0 * frac).round() as u32)
        };
        let path = vec![
            view.px((x0 + side * t.spool_radius, spool_y)),
            view.px(prox.at((side * t.pulley_radius_proximal, 0.0))),
            view.px(prox.at((side * t.pulley_radius_distal, -f.proximal_length))),
            view.px(dist.at((side * t.pulley_radius_distal, -0.8 * f.distal_length))),
        ];
        area.draw(&PathElement::new(path, style)).map_err(err)?;
    }
    // The object.
    let [ox, oy, yaw] = state.object_pose;
    if ox.is_finite() && oy.is_finite() {
        let pose = Frame {
            origin: (ox, oy),
            angle: if yaw.is_finite() { yaw } else { 0.0 },
        };
        let c = color(0);
        match object {
            Some(spec) => {
                for part in &spec.parts {
                    let pts: Vec<P> = part.iter().map(|v| pose.at((v[0], v[1]))).collect();
                    filled_poly(area, &view, &pts, c.mix(0.55).into_rgb(), Some(c))?;
                }
            }
            None => {
                let p = view.px((ox, oy));
                if view.inside(p) {
                    area.draw(&Circle::new(p, 10, c.mix(0.5).filled()))
                        .map_err(err)?;
                }
            }
        }
        let p = view.px((ox, oy));
        if view.inside(p) {
            area.draw(&Circle::new(p, 2, BLACK.filled())).map_err(err)?;
            // Orientation mark.
            let q = view.px(pose.at((0.006, 0.0)));
            area.draw(&PathElement::new(vec![p, q], BLACK.stroke_width(1)))
                .map_err(err)?;
        } else {
            let style = TextStyle::from((FAMILY, 14).into_font())
                .color(&c)
                .pos(Pos::new(HPos::Center, VPos::Bottom));
            area.draw(&Text::new(
                "object below the view",
                (w as i32 / 2, h as i32 - 4),
                style,
            ))
            .map_err(err)?;
        }
    }
    Ok(())
}

trait IntoRgb {
    fn into_rgb(self) -> RGBColor;
}

impl IntoRgb for RGBAColor {
    /// Blends with white (the figure's background) so fills stay opaque on every backend.
    fn into_rgb(self) -> RGBColor {
        let a = self.3;
        let m = |c: u8| (c as f64 * a + 255.0 * (1.0 - a)).round() as u8;
        RGBColor(m(self.0), m(self.1), m(self.2))
    }
}

/// A strip of frames of one episode, with each frame's step and actuator signals, and the
/// signals over the whole episode (the frames' steps marked) below.
pub struct EpisodeStrip<'a> {
    pub cfg: &'a SimConfig,
    pub view: &'a EpisodeView,
    /// Indices into `view.states`.
    pub steps: Vec<usize>,
    /// Pixel size of one frame (the picture of the hand).
    pub frame_size: (u32, u32),
}

const HEADER: u32 = 40;
const CAPTION: u32 = 92;
const SIGNALS: u32 = 230;

impl<'a> EpisodeStrip<'a> {
    pub fn new(cfg: &'a SimConfig, view: &'a EpisodeView, steps: &[usize]) -> Self {
        EpisodeStrip {
            cfg,
            view,
            steps: steps.to_vec(),
            frame_size: (250, 300),
        }
    }

    fn has_signals(&self) -> bool {
        self.view
            .states
            .iter()
            .any(|s| s.angle[0].is_finite() || s.torque[0].is_finite())
    }
}

fn fmt2(a: [f64; 2], digits: usize) -> String {
    let f = |x: f64| {
        if x.is_finite() {
            format!("{x:+.digits$}")
        } else {
            "–".into()
        }
    };
    format!("{}, {}", f(a[0]), f(a[1]))
}

fn fmt_action(a: [f64; 2]) -> String {
    let f = |x: f64| {
        if x.is_finite() {
            format!("{:+.0}°", x.to_degrees())
        } else {
            "–".into()
        }
    };
    format!("{}, {}", f(a[0]), f(a[1]))
}

impl Figure for EpisodeStrip<'_> {
    fn size(&self) -> (u32, u32) {
        let n = self.steps.len().max(1) as u32;
        let signals = if self.has_signals() { SIGNALS } else { 0 };
        (
            (n * self.frame_size.0).max(560),
            HEADER + self.frame_size.1 + CAPTION + signals,
        )
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (w, _) = area.dim_in_pixel();
        let v = self.view;
        let title = format!(
            "{}  (object {}{}; {} states)",
            v.id,
            v.label,
            v.end_reason
                .as_ref()
                .map(|r| format!(", end: {r}"))
                .unwrap_or_default(),
            v.states.len()
        );
        let (header, rest) = area.split_vertically(HEADER);
        header
            .draw(&Text::new(
                title,
                (10, 10),
                TextStyle::from((FAMILY, 20).into_font()),
            ))
            .map_err(err)?;
        let (frames, below) = rest.split_vertically(self.frame_size.1 + CAPTION);
        let n = self.steps.len().max(1);
        let fw = (w / n as u32).max(1);
        for (k, &s) in self.steps.iter().enumerate() {
            let Some(state) = v.states.get(s) else {
                return Err(format!(
                    "step {s} is beyond the episode's {} states",
                    v.states.len()
                ));
            };
            let x0 = k as i32 * fw as i32;
            let cell = frames
                .clone()
                .shrink((x0, 0), (fw, self.frame_size.1 + CAPTION));
            let (pic, cap) = cell.split_vertically(self.frame_size.1);
            pic.draw(&Rectangle::new(
                [(1, 1), (fw as i32 - 2, self.frame_size.1 as i32 - 2)],
                RGBColor(225, 225, 225).stroke_width(1),
            ))
            .map_err(err)?;
            let inner = pic.margin(4, 4, 4, 4);
            draw_hand(&inner, self.cfg, state, v.object.as_ref())?;
            let style = TextStyle::from((FAMILY, 14).into_font());
            let lines = [
                format!("step {}", state.step),
                format!("angle {} rad", fmt2(state.angle, 3)),
                format!("torque {} N·m", fmt2(state.torque, 3)),
                format!("action {}", fmt_action(state.action)),
                format!("tension {} N", fmt2(state.tension, 1)),
            ];
            for (j, line) in lines.iter().enumerate() {
                let st = if j == 0 {
                    TextStyle::from((FAMILY, 16).into_font())
                } else {
                    style.clone()
                };
                cap.draw(&Text::new(line.clone(), (8, 4 + 17 * j as i32), st))
                    .map_err(err)?;
            }
        }
        if self.has_signals() {
            let marks: Vec<usize> = self
                .steps
                .iter()
                .filter_map(|&s| v.states.get(s).map(|x| x.step))
                .collect();
            let (left, right) = below.split_horizontally(w / 2);
            let first = v.states.first().map(|s| s.angle).unwrap_or([0.0; 2]);
            signal_chart(
                &left,
                "actuator angle − first state (rad)",
                v,
                |s, i| s.angle[i] - first[i],
                &marks,
            )?;
            signal_chart(
                &right,
                "actuator torque (N·m)",
                v,
                |s, i| s.torque[i],
                &marks,
            )?;
        }
        Ok(())
    }
}

fn signal_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    v: &EpisodeView,
    value: impl Fn(&StateView, usize) -> f64,
    marks: &[usize],
) -> Result<(), String> {
    let pts: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|i| {
            v.states
                .iter()
                .map(|s| (s.step as f64, value(s, i)))
                .filter(|p| p.1.is_finite())
                .collect()
        })
        .collect();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in pts.iter().flatten() {
        lo = lo.min(p.1);
        hi = hi.max(p.1);
    }
    if !lo.is_finite() {
        return Ok(());
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    let (lo, hi) = (lo - pad, hi + pad);
    let xmax = v.states.last().map_or(1, |s| s.step.max(1)) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, 15))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..xmax, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("step")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style((FAMILY, 12))
        .axis_desc_style((FAMILY, 13))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(err)?;
    for &m in marks {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(m as f64, lo), (m as f64, hi)],
                RGBColor(170, 170, 170).stroke_width(1),
            )))
            .map_err(err)?;
    }
    for (i, series) in pts.into_iter().enumerate() {
        let c = color(i + 1);
        chart
            .draw_series(LineSeries::new(series, c.stroke_width(2)))
            .map_err(err)?
            .label(format!("actuator {}", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(190, 190, 190))
        .label_font((FAMILY, 12))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Writes a strip of the frames at `steps` (indices into `view.states`) of an episode to `path`
/// (`.png` or `.svg`), with the geometry of `cfg`.
pub fn render_episode(
    cfg: &SimConfig,
    view: &EpisodeView,
    steps: &[usize],
    path: &Path,
) -> Result<(), SimError> {
    if steps.is_empty() {
        return Err(SimError::Render("no frames to draw".into()));
    }
    if let Some(&s) = steps.iter().find(|&&s| s >= view.states.len()) {
        return Err(SimError::Render(format!(
            "step {s} is beyond episode {}'s {} states",
            view.id,
            view.states.len()
        )));
    }
    proprio_plot::save(&EpisodeStrip::new(cfg, view, steps), path)
        .map_err(|e| SimError::Render(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_evenly_spaced_with_both_ends() {
        assert_eq!(frame_steps(101, 6), vec![0, 20, 40, 60, 80, 100]);
        assert_eq!(frame_steps(3, 6), vec![0, 1, 2]);
        assert_eq!(frame_steps(10, 1), vec![0]);
        assert!(frame_steps(0, 4).is_empty());
    }

    #[test]
    fn clipping_keeps_the_part_inside() {
        let sq = [(-10, -10), (10, -10), (10, 10), (-10, 10)];
        let c = clip(&sq, 0, 0, 100, 100);
        assert_eq!(c.len(), 4);
        assert!(c
            .iter()
            .all(|&(x, y)| (0..=10).contains(&x) && (0..=10).contains(&y)));
        assert!(clip(&sq, 20, 20, 30, 30).is_empty());
    }

    #[test]
    fn forward_kinematics_matches_the_simulated_fingertips() {
        let cfg = SimConfig::default();
        let mut h = crate::Hand::new(&cfg);
        h.actuators[0].goal = 0.8;
        h.actuators[1].goal = 0.5;
        h.run(1500);
        for i in 0..2 {
            let st = h.finger_state(i);
            let (_, dist) = finger_frames(&cfg, i, st.q);
            let tip = dist.at((0.0, -cfg.finger.distal_length));
            let d = (tip.0 - st.tip[0]).hypot(tip.1 - st.tip[1]);
            assert!(d < 5e-4, "finger {i}: tip {tip:?} vs {:?}", st.tip);
        }
    }
}
