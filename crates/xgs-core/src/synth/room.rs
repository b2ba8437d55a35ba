//! The procedural room and its CPU ray caster: analytic ray–primitive intersection (planes,
//! axis-aligned boxes, spheres, vertical cylinders), solid procedural textures (checkers,
//! stripes, value noise) so that tracking has gradients everywhere, and Lambertian shading with
//! an ambient term. It shares no code with the splat renderer on purpose: scenes made here are
//! ground truth for it.
//!
//! World frame: z up, floor at z = 0. Camera frame: OpenCV (x right, y down, z forward); the
//! ray of pixel (row m, column n) goes through `((n − cx)/fx, (m − cy)/fy, 1)`: integer pixel
//! centres, the convention of [`crate::camera::Intrinsics`] and of real datasets' calibrations
//! (`camera::to_gpu_camera` shifts it by half a pixel for the rasterizer).

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::SynthConfig;
use crate::camera::look_at;
use crate::se3::Pose;

/// Region id of pixels that see no object (matches `SemanticInput::BACKGROUND`).
pub const NO_INSTANCE: u16 = u16::MAX;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Texture {
    /// 3-D checkerboard of cell size `cell`.
    Checker { cell: f64, a: [f64; 3], b: [f64; 3] },
    /// Smooth stripes along `axis` (0 = x, 1 = y, 2 = z) with the given period.
    Stripes {
        period: f64,
        axis: usize,
        a: [f64; 3],
        b: [f64; 3],
    },
    /// Value noise of the given feature size, modulating a base colour.
    Noise {
        scale: f64,
        base: [f64; 3],
        seed: u32,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Points with `normal · p = offset`; `normal` faces into the room.
    Plane {
        normal: Vector3<f64>,
        offset: f64,
    },
    Cuboid {
        min: Point3<f64>,
        max: Point3<f64>,
    },
    Sphere {
        center: Point3<f64>,
        radius: f64,
    },
    /// Vertical cylinder standing on `base` (its bottom centre), with caps.
    Cylinder {
        base: Point3<f64>,
        radius: f64,
        height: f64,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    pub shape: Shape,
    pub texture: Texture,
    pub class: String,
    pub instance: u16,
}

/// The room: objects, indexed by instance id.
#[derive(Clone, Debug, PartialEq)]
pub struct Room {
    pub objects: Vec<Object>,
    /// Half extents of the room in x and y; height in z.
    pub half_x: f64,
    pub half_y: f64,
    pub height: f64,
}

fn hash(x: i64, y: i64, z: i64, seed: u32) -> f64 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (z as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
        ^ (seed as u64).wrapping_mul(0x27D4_EB2F_1656_67C5);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

fn value_noise(p: Vector3<f64>, seed: u32) -> f64 {
    let f = p.map(f64::floor);
    let t = (p - f).map(|v| v * v * (3.0 - 2.0 * v));
    let (x, y, z) = (f.x as i64, f.y as i64, f.z as i64);
    let mut acc = 0.0;
    for dz in 0..2 {
        for dy in 0..2 {
            for dx in 0..2 {
                let w = (if dx == 1 { t.x } else { 1.0 - t.x })
                    * (if dy == 1 { t.y } else { 1.0 - t.y })
                    * (if dz == 1 { t.z } else { 1.0 - t.z });
                acc += w * hash(x + dx, y + dy, z + dz, seed);
            }
        }
    }
    acc
}

fn mix(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    std::array::from_fn(|i| a[i] * (1.0 - t) + b[i] * t)
}

impl Texture {
    pub fn albedo(&self, p: &Point3<f64>) -> [f64; 3] {
        match *self {
            Texture::Checker { cell, a, b } => {
                let s = (p.x / cell).floor() + (p.y / cell).floor() + (p.z / cell).floor();
                if (s as i64).rem_euclid(2) == 0 { a } else { b }
            }
            Texture::Stripes { period, axis, a, b } => {
                let v = p.coords[axis.min(2)];
                mix(a, b, 0.5 + 0.5 * (std::f64::consts::TAU * v / period).sin())
            }
            Texture::Noise { scale, base, seed } => {
                let q = p.coords / scale;
                let n = 0.6 * value_noise(q, seed) + 0.4 * value_noise(q * 2.7, seed ^ 0x5bd1);
                base.map(|c| (c * (0.45 + 1.1 * n)).clamp(0.0, 1.0))
            }
        }
    }
}

/// Nearest hit `t > EPS` of the ray `o + t·d` with the shape, with the outward normal.
fn intersect(shape: &Shape, o: &Point3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    const EPS: f64 = 1e-9;
    match *shape {
        Shape::Plane { normal, offset } => {
            let den = normal.dot(d);
            if den >= -EPS {
                return None; // seen from behind or edge-on
            }
            let t = (offset - normal.dot(&o.coords)) / den;
            (t > EPS).then_some((t, normal))
        }
        Shape::Cuboid { min, max } => {
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            let mut axis = 0;
            for i in 0..3 {
                if d[i].abs() < 1e-15 {
                    if o[i] < min[i] || o[i] > max[i] {
                        return None;
                    }
                    continue;
                }
                let (a, b) = ((min[i] - o[i]) / d[i], (max[i] - o[i]) / d[i]);
                let (near, far) = if a < b { (a, b) } else { (b, a) };
                if near > t0 {
                    t0 = near;
                    axis = i;
                }
                t1 = t1.min(far);
            }
            if t0 > t1 || t0 <= EPS {
                return None;
            }
            let mut n = Vector3::zeros();
            n[axis] = -d[axis].signum();
            Some((t0, n))
        }
        Shape::Sphere { center, radius } => {
            let oc = o - center;
            let a = d.norm_squared();
            let b = oc.dot(d);
            let c = oc.norm_squared() - radius * radius;
            let disc = b * b - a * c;
            if disc < 0.0 {
                return None;
            }
            let t = (-b - disc.sqrt()) / a;
            (t > EPS).then(|| (t, ((o + d * t) - center) / radius))
        }
        Shape::Cylinder {
            base,
            radius,
            height,
        } => {
            let mut best: Option<(f64, Vector3<f64>)> = None;
            let (ox, oy) = (o.x - base.x, o.y - base.y);
            let a = d.x * d.x + d.y * d.y;
            if a > 1e-15 {
                let b = ox * d.x + oy * d.y;
                let c = ox * ox + oy * oy - radius * radius;
                let disc = b * b - a * c;
                if disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / a;
                    let z = o.z + t * d.z - base.z;
                    if t > EPS && (0.0..=height).contains(&z) {
                        let n = Vector3::new(ox + t * d.x, oy + t * d.y, 0.0) / radius;
                        best = Some((t, n));
                    }
                }
            }
            if d.z.abs() > 1e-15 {
                for (zc, nz) in [(base.z + height, 1.0), (base.z, -1.0)] {
                    let t = (zc - o.z) / d.z;
                    let (px, py) = (ox + t * d.x, oy + t * d.y);
                    if t > EPS
                        && px * px + py * py <= radius * radius
                        && best.is_none_or(|(bt, _)| t < bt)
                    {
                        best = Some((t, Vector3::new(0.0, 0.0, nz)));
                    }
                }
            }
            best
        }
    }
}

/// What one camera ray sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter for the unnormalised direction.
    pub t: f64,
    pub point: Point3<f64>,
    pub normal: Vector3<f64>,
    pub object: usize,
}

const AMBIENT: f64 = 0.3;

impl Room {
    /// A room laid out from `seed`: floor, four walls, an optional ceiling and seven objects
    /// (boxes, spheres, cylinders) placed near the middle, clear of the camera path.
    pub fn generate(seed: u64, ceiling: bool) -> Room {
        let (hx, hy, h) = (2.5, 3.0, 2.6);
        // The steps share one generator: their order, and the order of the draws in each, is
        // what makes a seed's room, so scenes stay the same across versions.
        let mut room = RoomBuilder {
            rng: StdRng::seed_from_u64(seed),
            objects: Vec::new(),
        };
        room.floor();
        room.walls(hx, hy);
        if ceiling {
            room.ceiling(h);
        }
        room.boxes();
        room.spheres();
        room.cylinders(h);
        Room {
            objects: room.objects,
            half_x: hx,
            half_y: hy,
            height: h,
        }
    }

    /// Whether `p` is inside the room's box (with a little slack): floor, walls and ceiling are
    /// planes, bounded here so that walls end at the room height when there is no ceiling.
    fn contains(&self, p: &Point3<f64>) -> bool {
        const SLACK: f64 = 1e-6;
        p.x.abs() <= self.half_x + SLACK
            && p.y.abs() <= self.half_y + SLACK
            && (-SLACK..=self.height + SLACK).contains(&p.z)
    }

    /// Nearest object along `o + t·d`.
    pub fn cast(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (i, obj) in self.objects.iter().enumerate() {
            if let Some((t, n)) = intersect(&obj.shape, o, d)
                && best.is_none_or(|b| t < b.t)
                && (!matches!(obj.shape, Shape::Plane { .. }) || self.contains(&(o + d * t)))
            {
                best = Some(Hit {
                    t,
                    point: o + d * t,
                    normal: n,
                    object: i,
                });
            }
        }
        best
    }

    /// Lambertian colour of a hit, lit by a fixed directional light plus ambient.
    pub fn shade(&self, hit: &Hit) -> [f64; 3] {
        let light = Vector3::new(0.35, -0.45, 1.0).normalize();
        let lambert = hit.normal.dot(&light).max(0.0);
        let albedo = self.objects[hit.object].texture.albedo(&hit.point);
        albedo.map(|a| (a * (AMBIENT + (1.0 - AMBIENT) * lambert)).clamp(0.0, 1.0))
    }
}

/// A room being laid out: the objects so far (instance id = index) and the generator that
/// places and colours them.
struct RoomBuilder {
    rng: StdRng,
    objects: Vec<Object>,
}

/// Points with `normal · p = offset`.
fn plane(normal: [f64; 3], offset: f64) -> Shape {
    Shape::Plane {
        normal: Vector3::from(normal),
        offset,
    }
}

impl RoomBuilder {
    fn colour(&mut self) -> [f64; 3] {
        std::array::from_fn(|_| self.rng.random_range(0.15..0.95))
    }

    /// `v` moved by up to 12 cm.
    fn jitter(&mut self, v: f64) -> f64 {
        v + self.rng.random_range(-0.12..0.12)
    }

    fn push(&mut self, shape: Shape, texture: Texture, class: &str) {
        let instance = self.objects.len() as u16;
        self.objects.push(Object {
            shape,
            texture,
            class: class.into(),
            instance,
        });
    }

    fn floor(&mut self) {
        let a = self.colour();
        let tex = Texture::Checker {
            cell: 0.5,
            a,
            b: [0.9, 0.9, 0.85],
        };
        self.push(plane([0.0, 0.0, 1.0], 0.0), tex, "floor");
    }

    /// The walls at x = ±`hx` and y = ±`hy`, striped along the wall.
    fn walls(&mut self, hx: f64, hy: f64) {
        let walls = [
            ([1.0, 0.0, 0.0], -hx),
            ([-1.0, 0.0, 0.0], -hx),
            ([0.0, 1.0, 0.0], -hy),
            ([0.0, -1.0, 0.0], -hy),
        ];
        for (i, (n, off)) in walls.into_iter().enumerate() {
            let tex = Texture::Stripes {
                period: 0.4 + 0.1 * i as f64,
                axis: if i < 2 { 1 } else { 0 },
                a: self.colour(),
                b: self.colour(),
            };
            self.push(plane(n, off), tex, "wall");
        }
    }

    /// The ceiling at height `h` (draws nothing from the generator).
    fn ceiling(&mut self, h: f64) {
        let tex = Texture::Noise {
            scale: 0.6,
            base: [0.85, 0.85, 0.8],
            seed: 7,
        };
        self.push(plane([0.0, 0.0, -1.0], -h), tex, "ceiling");
    }

    /// Table, cabinet and crate standing on the floor, checkered.
    fn boxes(&mut self) {
        let boxes = [
            ("table", [-0.9, 0.8], [0.5, 0.35, 0.7]),
            ("cabinet", [1.1, 1.6], [0.3, 0.45, 0.9]),
            ("crate", [0.2, 0.2], [0.22, 0.22, 0.3]),
        ];
        for (class, [x, y], [sx, sy, sz]) in boxes {
            let (x, y) = (self.jitter(x), self.jitter(y));
            let shape = Shape::Cuboid {
                min: Point3::new(x - sx, y - sy, 0.0),
                max: Point3::new(x + sx, y + sy, sz),
            };
            let tex = Texture::Checker {
                cell: self.rng.random_range(0.08..0.16),
                a: self.colour(),
                b: self.colour(),
            };
            self.push(shape, tex, class);
        }
    }

    /// A ball on the floor and a globe on the table, with noise textures.
    fn spheres(&mut self) {
        let spheres = [
            ("ball", [-0.3, -0.2, 0.25], 0.25),
            ("globe", [-0.9, 0.8, 0.95], 0.25),
        ];
        for (class, [x, y, z], r) in spheres {
            let shape = Shape::Sphere {
                center: Point3::new(self.jitter(x), self.jitter(y), z),
                radius: r,
            };
            let tex = Texture::Noise {
                scale: 0.12,
                base: self.colour(),
                seed: self.rng.random(),
            };
            self.push(shape, tex, class);
        }
    }

    /// A bin and a column as tall as the room (`h`), striped horizontally.
    fn cylinders(&mut self, h: f64) {
        let cylinders = [
            ("bin", [0.9, 0.3], 0.18, 0.55),
            ("column", [-1.6, 2.2], 0.2, h),
        ];
        for (class, [x, y], r, height) in cylinders {
            let shape = Shape::Cylinder {
                base: Point3::new(self.jitter(x), self.jitter(y), 0.0),
                radius: r,
                height,
            };
            let tex = Texture::Stripes {
                period: 0.12,
                axis: 2,
                a: self.colour(),
                b: self.colour(),
            };
            self.push(shape, tex, class);
        }
    }
}

/// The camera path: a gentle arc on the near side of the room looking at its middle, with a
/// slow height bob so the motion is not planar; [`super::Motion::Sweep`] adds yaw and roll
/// sweeps on a shorter stretch of the arc.
pub fn camera_pose(cfg: &SynthConfig, i: usize) -> Pose {
    let s = if cfg.frames > 1 {
        i as f64 / (cfg.frames - 1) as f64
    } else {
        0.0
    };
    if cfg.motion == super::Motion::Sweep {
        return sweep_pose(cfg, s, i as f64 * cfg.frame_interval);
    }
    let half = cfg.arc_degrees.to_radians() / 2.0;
    let a = -std::f64::consts::FRAC_PI_2 - half + 2.0 * half * s;
    let eye = Point3::new(
        cfg.arc_radius * a.cos(),
        cfg.arc_radius * a.sin(),
        cfg.camera_height + 0.05 * (std::f64::consts::PI * s).sin(),
    );
    look_at(eye, Point3::new(0.0, 0.4, 0.55))
}

/// Yaw amplitude and period of the sweep (degrees, seconds): 85°/s at its peak.
const SWEEP_YAW: (f64, f64) = (18.0, 1.33);
/// Roll amplitude and period of the sweep: 60°/s at its peak.
const SWEEP_ROLL: (f64, f64) = (9.0, 0.95);
/// Pitch amplitude and period of the sweep.
const SWEEP_PITCH: (f64, f64) = (5.0, 1.7);

/// The sweep's pose at arc position `s` ∈ [0, 1] and time `t` (seconds): a fifth of the arc
/// travelled, yaw about the world's vertical, pitch and roll about the camera's own axes.
fn sweep_pose(cfg: &SynthConfig, s: f64, t: f64) -> Pose {
    use std::f64::consts::TAU;
    let half = cfg.arc_degrees.to_radians() / 10.0;
    let a = -std::f64::consts::FRAC_PI_2 - half + 2.0 * half * s;
    let eye = Point3::new(
        cfg.arc_radius * a.cos(),
        cfg.arc_radius * a.sin(),
        cfg.camera_height,
    );
    let base = look_at(eye, Point3::new(0.0, 0.4, 0.55));
    let wave = |(amp, period): (f64, f64)| amp.to_radians() * (TAU * t / period).sin();
    let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), wave(SWEEP_YAW));
    let pitch = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), wave(SWEEP_PITCH));
    let roll = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), wave(SWEEP_ROLL));
    Pose::from_parts(base.translation, yaw * base.rotation * pitch * roll)
}

/// One rendered view.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Row-major RGB in [0, 1].
    pub rgb: Vec<[f64; 3]>,
    /// z-depth along the optical axis in metres; 0 where nothing was hit.
    pub depth: Vec<f64>,
    /// Instance id per pixel, [`NO_INSTANCE`] where nothing was hit.
    pub instance: Vec<u16>,
}

/// Ray-casts the room from camera-to-world `pose`.
pub fn render(room: &Room, cfg: &SynthConfig, pose: &Pose) -> View {
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let mut view = View {
        rgb: Vec::with_capacity(w * h),
        depth: Vec::with_capacity(w * h),
        instance: Vec::with_capacity(w * h),
    };
    let o = Point3::from(pose.translation.vector);
    for m in 0..h {
        for n in 0..w {
            // z component 1 in the camera frame, so the ray parameter is the z-depth.
            let dc = Vector3::new(
                (n as f64 - cfg.cx) / cfg.fx,
                (m as f64 - cfg.cy) / cfg.fy,
                1.0,
            );
            let d = pose.rotation * dc;
            match room.cast(&o, &d) {
                Some(hit) => {
                    view.rgb.push(room.shade(&hit));
                    view.depth.push(hit.t);
                    view.instance.push(room.objects[hit.object].instance);
                }
                None => {
                    view.rgb.push([0.0; 3]);
                    view.depth.push(0.0);
                    view.instance.push(NO_INSTANCE);
                }
            }
        }
    }
    view
}
