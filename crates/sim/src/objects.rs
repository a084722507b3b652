//! Grasped objects: prisms given by 2-D outlines (metres, counter-clockwise, centred on the
//! area centroid). Concave outlines are split into convex pieces for the collision detector.
//!
//! Catalogues: [`paper_objects`] (the paper's eight training objects), [`generalization_objects`]
//! (four shape categories over the paper's size ranges, with small imperfections),
//! [`openhand_objects`] (the six objects of the OpenHand recordings), and user objects from a JSON
//! outline file ([`objects_from_json`]).

use std::f64::consts::{PI, TAU};
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::SimError;

/// One object: a prism whose cross-section is the union of `parts` (each a simple polygon).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectSpec {
    pub name: String,
    /// Shape category (`circular`, `semi-circular`, `square`, `elliptical`, or the name itself).
    pub category: String,
    /// Simple polygons, metres, counter-clockwise.
    pub parts: Vec<Vec<[f64; 2]>>,
}

fn signed_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

fn centroid(p: &[[f64; 2]]) -> ([f64; 2], f64) {
    let n = p.len();
    let a = signed_area(p);
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (u, v) = (p[i], p[(i + 1) % n]);
        let c = u[0] * v[1] - v[0] * u[1];
        cx += (u[0] + v[0]) * c;
        cy += (u[1] + v[1]) * c;
    }
    ([cx / (6.0 * a), cy / (6.0 * a)], a)
}

/// Whether a counter-clockwise polygon is convex.
pub fn is_convex(p: &[[f64; 2]]) -> bool {
    let n = p.len();
    (0..n).all(|i| {
        let (a, b, c) = (p[i], p[(i + 1) % n], p[(i + 2) % n]);
        (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) >= -1e-12
    })
}

impl ObjectSpec {
    /// Builds an object, orienting every part counter-clockwise and moving the area centroid of
    /// the union (parts assumed not to overlap much) to the origin.
    pub fn new(
        name: impl Into<String>,
        category: impl Into<String>,
        parts: Vec<Vec<[f64; 2]>>,
    ) -> Result<Self, SimError> {
        let name = name.into();
        if parts.is_empty() || parts.iter().any(|p| p.len() < 3) {
            return Err(SimError::Object(format!(
                "object `{name}`: every part needs ≥ 3 vertices"
            )));
        }
        let mut parts = parts;
        let (mut cx, mut cy, mut at) = (0.0, 0.0, 0.0);
        for p in &mut parts {
            if signed_area(p) < 0.0 {
                p.reverse();
            }
            let (c, a) = centroid(p);
            if a.is_nan() || a <= 0.0 {
                return Err(SimError::Object(format!(
                    "object `{name}`: a part has zero area"
                )));
            }
            cx += c[0] * a;
            cy += c[1] * a;
            at += a;
        }
        let (cx, cy) = (cx / at, cy / at);
        for p in &mut parts {
            for v in p.iter_mut() {
                v[0] -= cx;
                v[1] -= cy;
            }
        }
        Ok(ObjectSpec {
            name,
            category: category.into(),
            parts,
        })
    }

    /// Cross-section area, m² (sum over parts).
    pub fn area(&self) -> f64 {
        self.parts.iter().map(|p| signed_area(p)).sum()
    }

    /// Largest extent across (m): the largest distance between two vertices.
    pub fn size(&self) -> f64 {
        let v: Vec<[f64; 2]> = self.parts.iter().flatten().copied().collect();
        let mut d: f64 = 0.0;
        for i in 0..v.len() {
            for j in i + 1..v.len() {
                d = d.max((v[i][0] - v[j][0]).hypot(v[i][1] - v[j][1]));
            }
        }
        d
    }

    /// Uniformly scaled copy.
    pub fn scaled(&self, name: impl Into<String>, s: f64) -> ObjectSpec {
        ObjectSpec {
            name: name.into(),
            category: self.category.clone(),
            parts: self
                .parts
                .iter()
                .map(|p| p.iter().map(|v| [v[0] * s, v[1] * s]).collect())
                .collect(),
        }
    }
}

// ----- outline primitives (metres) -----

fn ellipse(a: f64, b: f64, n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = TAU * i as f64 / n as f64;
            [a * t.cos(), b * t.sin()]
        })
        .collect()
}

fn regular(r: f64, n: usize, phase: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = phase + TAU * i as f64 / n as f64;
            [r * t.cos(), r * t.sin()]
        })
        .collect()
}

/// A rectangle with corners rounded by radius `rc` (`rc = 0`: sharp).
fn rounded_rect(w: f64, h: f64, rc: f64, per_corner: usize) -> Vec<[f64; 2]> {
    if rc <= 0.0 {
        return vec![
            [-w / 2.0, -h / 2.0],
            [w / 2.0, -h / 2.0],
            [w / 2.0, h / 2.0],
            [-w / 2.0, h / 2.0],
        ];
    }
    let (hx, hy) = (w / 2.0 - rc, h / 2.0 - rc);
    let centers = [[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]];
    let mut out = Vec::new();
    for (k, c) in centers.iter().enumerate() {
        let a0 = -PI / 2.0 + k as f64 * PI / 2.0;
        for j in 0..=per_corner {
            let t = a0 + PI / 2.0 * j as f64 / per_corner as f64;
            out.push([c[0] + rc * t.cos(), c[1] + rc * t.sin()]);
        }
    }
    out
}

fn star(ro: f64, ri: f64, points: usize) -> Vec<[f64; 2]> {
    (0..2 * points)
        .map(|i| {
            let t = PI / 2.0 + PI * i as f64 / points as f64;
            let r = if i % 2 == 0 { ro } else { ri };
            [r * t.cos(), r * t.sin()]
        })
        .collect()
}

/// Half disc of radius `r`, flat side down, with the two corners rounded by `rc`.
fn half_disc(r: f64, rc: f64, n: usize) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    if rc > 0.0 {
        // rounded corners: small arcs at (±(r-rc), rc)
        let m = 4;
        for j in 0..=m {
            let t = -PI / 2.0 + PI / 2.0 * j as f64 / m as f64;
            out.push([(r - rc) + rc * t.cos(), rc + rc * t.sin()]);
        }
        let t0 = (rc / r).asin();
        for i in 1..n {
            let t = t0 + (PI - 2.0 * t0) * i as f64 / n as f64;
            out.push([r * t.cos(), r * t.sin()]);
        }
        for j in 0..=m {
            let t = PI + PI / 2.0 * j as f64 / m as f64;
            out.push([-(r - rc) + rc * t.cos(), rc + rc * t.sin()]);
        }
    } else {
        for i in 0..=n {
            let t = PI * i as f64 / n as f64;
            out.push([r * t.cos(), r * t.sin()]);
        }
    }
    out
}

/// A crescent: the outer disc of radius `ro` less a disc of radius `ri` offset by `d` along +x.
fn crescent(ro: f64, ri: f64, d: f64, n: usize) -> Vec<[f64; 2]> {
    // Intersection angles of the two circles.
    let xi = (ro * ro - ri * ri + d * d) / (2.0 * d);
    let yi = (ro * ro - xi * xi).max(0.0).sqrt();
    let to = yi.atan2(xi); // outer arc from to to 2π - to (the left, thick side)
    let ti = yi.atan2(xi - d); // inner arc angle at the intersection, seen from the inner centre
    let mut out = Vec::new();
    for i in 0..=n {
        let t = to + (TAU - 2.0 * to) * i as f64 / n as f64;
        out.push([ro * t.cos(), ro * t.sin()]);
    }
    // back along the inner circle (the hole's boundary, clockwise), lower to upper intersection
    for i in 1..n {
        let s = -ti - (TAU - 2.0 * ti) * i as f64 / n as f64;
        out.push([d + ri * s.cos(), ri * s.sin()]);
    }
    out
}

/// A smooth, arbitrary curved blob r(θ) = r0·(1 + Σ a_k cos(kθ + φ_k)).
fn blob(r0: f64, harmonics: &[(usize, f64, f64)], n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = TAU * i as f64 / n as f64;
            let r = r0
                * (1.0
                    + harmonics
                        .iter()
                        .map(|&(k, a, p)| a * (k as f64 * t + p).cos())
                        .sum::<f64>());
            [r * t.cos(), r * t.sin()]
        })
        .collect()
}

fn translate(p: Vec<[f64; 2]>, dx: f64, dy: f64) -> Vec<[f64; 2]> {
    p.into_iter().map(|v| [v[0] + dx, v[1] + dy]).collect()
}

const MM: f64 = 1e-3;

/// Scale of the duck drawing (drawn in mm units at 1.25×).
const DUCK: f64 = 0.8 * MM;

/// The rubber-duck silhouette as convex parts: body, head, beak, tail (about 46 mm long).
fn duck_parts() -> Vec<Vec<[f64; 2]>> {
    let body = translate(ellipse(24.0 * DUCK, 14.0 * DUCK, 32), 0.0, 0.0);
    let head = translate(regular(10.0 * DUCK, 24, 0.0), 11.0 * DUCK, 17.0 * DUCK);
    let beak = vec![
        [19.0 * DUCK, 19.0 * DUCK],
        [29.0 * DUCK, 15.5 * DUCK],
        [19.5 * DUCK, 13.0 * DUCK],
    ];
    let tail = vec![
        [-20.0 * DUCK, 3.0 * DUCK],
        [-29.0 * DUCK, 12.0 * DUCK],
        [-23.0 * DUCK, -2.0 * DUCK],
    ];
    vec![body, head, beak, tail]
}

fn obj(name: &str, category: &str, parts: Vec<Vec<[f64; 2]>>) -> ObjectSpec {
    ObjectSpec::new(name, category, parts).expect("built-in object is valid")
}

/// The paper's eight training objects (§IV-A), 25–50 mm across.
pub fn paper_objects() -> Vec<ObjectSpec> {
    vec![
        obj(
            "square",
            "square",
            vec![rounded_rect(30.0 * MM, 30.0 * MM, 0.0, 0)],
        ),
        obj("star", "star", vec![star(22.0 * MM, 11.0 * MM, 5)]),
        obj(
            "curved",
            "curved",
            vec![blob(
                17.0 * MM,
                &[(2, 0.18, 0.3), (3, 0.10, 1.1), (5, 0.04, 2.0)],
                64,
            )],
        ),
        obj(
            "half-circle",
            "semi-circular",
            vec![half_disc(22.0 * MM, 0.0, 32)],
        ),
        obj("circle", "circular", vec![regular(18.0 * MM, 48, 0.0)]),
        obj("hexagon", "hexagon", vec![regular(18.0 * MM, 6, 0.0)]),
        obj(
            "ellipse",
            "elliptical",
            vec![ellipse(23.0 * MM, 14.0 * MM, 48)],
        ),
        obj("duck", "duck", duck_parts()),
    ]
}

/// Size factors of a category's generalization set (fractions of the trained object's size).
fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

/// Deterministic small imperfections: anisotropic scale ±2 % and radial jitter 0.4 %.
fn imperfect(p: Vec<[f64; 2]>, key: &str) -> Vec<[f64; 2]> {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in key.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x100000001b3);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(h);
    let sx = 1.0 + rng.random_range(-0.02..0.02);
    let sy = 1.0 + rng.random_range(-0.02..0.02);
    p.into_iter()
        .map(|v| {
            let j = 1.0 + rng.random_range(-0.004..0.004);
            [v[0] * sx * j, v[1] * sy * j]
        })
        .collect()
}

/// The generalization set (§IV-C): circular 7 objects (32–194 % of the trained size),
/// semi-circular 6 (56–182 %), square 9 (44–135 %), elliptical 7 (79–146 %), with rounded corners
/// and slight asymmetry. Names are `<category>-<percent>`.
pub fn generalization_objects() -> Vec<ObjectSpec> {
    let mut out = Vec::new();
    for s in linspace(0.32, 1.94, 7) {
        let name = format!("circular-{:.0}", s * 100.0);
        let p = imperfect(regular(18.0 * MM * s, 48, 0.0), &name);
        out.push(obj(&name, "circular", vec![p]));
    }
    for s in linspace(0.56, 1.82, 6) {
        let name = format!("semi-circular-{:.0}", s * 100.0);
        let r = 22.0 * MM * s;
        let p = imperfect(half_disc(r, 0.08 * r, 32), &name);
        out.push(obj(&name, "semi-circular", vec![p]));
    }
    for s in linspace(0.44, 1.35, 9) {
        let name = format!("square-{:.0}", s * 100.0);
        let w = 30.0 * MM * s;
        let p = imperfect(rounded_rect(w, w, 0.08 * w, 4), &name);
        out.push(obj(&name, "square", vec![p]));
    }
    for s in linspace(0.79, 1.46, 7) {
        let name = format!("elliptical-{:.0}", s * 100.0);
        let p = imperfect(ellipse(23.0 * MM * s, 14.0 * MM * s, 48), &name);
        out.push(obj(&name, "elliptical", vec![p]));
    }
    out
}

/// The six objects of the OpenHand recordings (labels as there). Dimensions are read as
/// diameters/axes: `ellipse` 40 × 20 mm, `crescent` outer Ø 50 mm less an inner Ø 40 mm disc;
/// `obj` ("an arbitrary shape") is a stand-in: an irregular rounded blob about 40 mm across.
pub fn openhand_objects() -> Vec<ObjectSpec> {
    vec![
        obj("cyl30", "circular", vec![regular(15.0 * MM, 48, 0.0)]),
        obj("cyl20", "circular", vec![regular(10.0 * MM, 40, 0.0)]),
        obj(
            "sqr",
            "square",
            vec![rounded_rect(20.0 * MM, 20.0 * MM, 0.0, 0)],
        ),
        obj(
            "ellipse",
            "elliptical",
            vec![ellipse(20.0 * MM, 10.0 * MM, 48)],
        ),
        obj(
            "crescent",
            "crescent",
            vec![crescent(25.0 * MM, 20.0 * MM, 12.0 * MM, 24)],
        ),
        obj(
            "obj",
            "arbitrary",
            vec![blob(
                19.0 * MM,
                &[(2, 0.12, 0.7), (3, 0.12, 0.2), (4, 0.05, 1.4)],
                64,
            )],
        ),
    ]
}

#[derive(Deserialize)]
struct JsonObject {
    name: String,
    #[serde(default)]
    category: Option<String>,
    #[serde(default)]
    outline: Option<Vec<[f64; 2]>>,
    #[serde(default)]
    parts: Option<Vec<Vec<[f64; 2]>>>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum JsonFile {
    Many {
        #[serde(default = "default_unit")]
        unit: String,
        objects: Vec<JsonObject>,
    },
    One {
        #[serde(default = "default_unit")]
        unit: String,
        #[serde(flatten)]
        object: JsonObject,
    },
}

fn default_unit() -> String {
    "mm".into()
}

/// Parses user objects from JSON text: `{"unit": "mm", "objects": [{"name": "cup", "category":
/// "circular", "outline": [[x, y], ...]}]}` (or one object at top level; `parts` instead of
/// `outline` for a union of polygons; `unit` is `mm` (default) or `m`).
pub fn objects_from_json_str(text: &str) -> Result<Vec<ObjectSpec>, SimError> {
    let file: JsonFile = serde_json::from_str(text).map_err(|e| SimError::Object(e.to_string()))?;
    let (unit, objs) = match file {
        JsonFile::Many { unit, objects } => (unit, objects),
        JsonFile::One { unit, object } => (unit, vec![object]),
    };
    let s = match unit.as_str() {
        "mm" => MM,
        "m" => 1.0,
        u => {
            return Err(SimError::Object(format!(
                "unknown unit `{u}`: expected mm or m"
            )))
        }
    };
    objs.into_iter()
        .map(|o| {
            let parts = match (o.outline, o.parts) {
                (Some(p), None) => vec![p],
                (None, Some(ps)) => ps,
                _ => {
                    return Err(SimError::Object(format!(
                        "object `{}`: give exactly one of outline, parts",
                        o.name
                    )))
                }
            };
            let parts = parts
                .into_iter()
                .map(|p| p.into_iter().map(|v| [v[0] * s, v[1] * s]).collect())
                .collect();
            let cat = o.category.unwrap_or_else(|| o.name.clone());
            ObjectSpec::new(o.name, cat, parts)
        })
        .collect()
}

pub fn objects_from_json(path: &Path) -> Result<Vec<ObjectSpec>, SimError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SimError::Object(format!("{}: {e}", path.display())))?;
    objects_from_json_str(&text).map_err(|e| SimError::Object(format!("{}: {e}", path.display())))
}

/// Resolves an object selection: `paper`, `generalization`, `openhand`, `all`, a JSON file, or a
/// comma-separated list of those and of object names from the built-in catalogues.
pub fn select_objects(sel: &str) -> Result<Vec<ObjectSpec>, SimError> {
    let catalogue: Vec<ObjectSpec> = paper_objects()
        .into_iter()
        .chain(generalization_objects())
        .chain(
            openhand_objects()
                .into_iter()
                .filter(|o| o.name != "ellipse"),
        )
        .collect();
    let mut out: Vec<ObjectSpec> = Vec::new();
    for item in sel.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let add: Vec<ObjectSpec> = match item {
            "paper" => paper_objects(),
            "generalization" => generalization_objects(),
            "openhand" => openhand_objects(),
            "all" => catalogue.clone(),
            f if f.to_ascii_lowercase().ends_with(".json") => objects_from_json(Path::new(f))?,
            name => vec![catalogue
                .iter()
                .find(|o| o.name == name)
                .cloned()
                .ok_or_else(|| SimError::Object(format!("unknown object `{name}`")))?],
        };
        for o in add {
            if out.iter().any(|x| x.name == o.name) {
                return Err(SimError::Object(format!(
                    "object `{}` selected twice",
                    o.name
                )));
            }
            out.push(o);
        }
    }
    if out.is_empty() {
        return Err(SimError::Object("no objects selected".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogues_have_the_papers_counts_and_sizes() {
        let p = paper_objects();
        assert_eq!(p.len(), 8);
        for o in &p {
            let s = o.size() / MM;
            assert!((25.0..=60.0).contains(&s), "{} is {s} mm", o.name);
        }
        let g = generalization_objects();
        let count = |c: &str| g.iter().filter(|o| o.category == c).count();
        assert_eq!(
            (
                count("circular"),
                count("semi-circular"),
                count("square"),
                count("elliptical")
            ),
            (7, 6, 9, 7)
        );
        assert_eq!(openhand_objects().len(), 6);
        let c = &openhand_objects()[0];
        assert!((c.area() - PI * 0.015f64.powi(2)).abs() / c.area() < 0.01);
    }

    #[test]
    fn crescent_is_a_simple_ccw_polygon() {
        let c = &openhand_objects()[4];
        assert!(!is_convex(&c.parts[0]));
        let a = c.area();
        assert!(a > 0.0 && a < 0.6 * PI * 0.025f64.powi(2), "{a}");
    }

    #[test]
    fn json_objects_parse() {
        let o = objects_from_json_str(r#"{"name":"tri","outline":[[0,0],[30,0],[0,30]]}"#).unwrap();
        assert_eq!(o[0].category, "tri");
        assert!((o[0].area() - 450e-6).abs() < 1e-9);
        assert!(select_objects("paper,cyl30").unwrap().len() == 9);
    }
}
