//! What the viewer draws, and where in rerun's entity tree.
//!
//! ```text
//! <prefix>/world/ground                 grid (static)
//! <prefix>/world/robot/<link>           Transform3D from truth; visual geometry below it (static)
//! <prefix>/world/body_trail             the body's path
//! <prefix>/world/feet/actual, /target   feet from truth (contact = green), planner targets
//! <prefix>/attitude/{roll,pitch,yaw}/{truth,estimate}   degrees
//! <prefix>/joints/<leg>/<joint>/{q,q_d} degrees;  <prefix>/torques/<leg>/<joint>  N·m
//! <prefix>/timing/<service>/compute_us, <prefix>/timing/latency_us
//! <prefix>/events                        text log: mode changes, safe mode
//! ```
//! Timelines: `sim_time` (s) and `wall_time`.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use quadvtc_shared::data::messages::{Command, Estimate, Setpoint, Telemetry, Truth};
use quadvtc_shared::robot::{origin_pose, LegId, RobotModel, VisualMesh};

const JOINTS: [&str; 3] = ["side_swing", "hip", "knee"];

/// Points of the body trail: the last 30 s at 10 Hz.
const TRAIL_POINTS: usize = 300;

/// The URDF's visual meshes the viewer draws and those it cannot (files in other formats, e.g.
/// Collada, each warned about once; files not found were named by the loader).
pub fn mesh_census(robot: &RobotModel) -> (u32, u32) {
    let (mut drawn, mut not_drawn) = (0, 0);
    let mut warned = std::collections::BTreeSet::new();
    for visual in robot.urdf.links.iter().flat_map(|l| l.visual.iter()) {
        match robot.visual_mesh(visual) {
            Some(VisualMesh::Drawable { .. }) => drawn += 1,
            Some(VisualMesh::Unsupported { path }) => {
                not_drawn += 1;
                if warned.insert(path.clone()) {
                    tracing::warn!("{}: not drawn (the viewer draws STL, OBJ and glTF/GLB meshes)", path.display());
                }
            }
            Some(VisualMesh::Missing { .. }) => not_drawn += 1,
            None => {}
        }
    }
    (drawn, not_drawn)
}

pub struct Scene {
    rec: rerun::RecordingStream,
    robot: RobotModel,
    prefix: String,
    frame_every: u64,
    curve_every: u64,
    calls: u64,
    trail: Vec<[f32; 3]>,
    last_truth: Option<Truth>,
    last_truth_send_ns: std::collections::VecDeque<(u64, u64)>,
    world: Option<crate::world_draw::WorldDrawing>,
}

fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    let c = q.coords;
    rerun::Quaternion::from_xyzw([c.x as f32, c.y as f32, c.z as f32, c.w as f32])
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

impl Scene {
    pub fn new(
        rec: rerun::RecordingStream,
        robot: &RobotModel,
        prefix: &str,
        frame_every: u64,
        curve_every: u64,
    ) -> Self {
        Scene {
            rec,
            robot: robot.clone(),
            prefix: prefix.trim_matches('/').to_string(),
            frame_every,
            curve_every,
            calls: 0,
            trail: Vec::new(),
            last_truth: None,
            last_truth_send_ns: std::collections::VecDeque::with_capacity(64),
            world: None,
        }
    }

    /// Draw this world's terrain, patches and pushes too.
    pub fn set_world(&mut self, world: crate::world_draw::WorldDrawing) {
        self.world = Some(world);
    }

    /// The terrain (a mesh, or boxes for steps) and the friction patches, once.
    fn log_world_static(&mut self) {
        let Some(w) = &self.world else { return };
        let description = rerun::TextDocument::from_markdown(w.description.clone());
        let (mesh, steps, patches) = (
            crate::world_draw::terrain_mesh(&w.terrain),
            crate::world_draw::step_boxes(&w.terrain),
            crate::world_draw::patch_tiles(&w.terrain),
        );
        if let Some(mesh) = mesh {
            self.log_static("world/terrain", &mesh);
        }
        if let Some(steps) = steps {
            self.log_static("world/terrain", &steps);
        }
        if let Some(patches) = patches {
            self.log_static("world/friction_patches", &patches);
        }
        self.log_static("world_description", &description);
    }

    /// A push at this tick: an arrow at the body and an event; the arrow cleared a second later.
    fn log_pushes(&mut self, t: &Truth, attitude: &UnitQuaternion<f64>) {
        let Some(w) = &mut self.world else { return };
        let time = t.header.sim_time;
        let clear = w.clear_due(time);
        let mark = w.push_at(t.header.tick, time, t.body_position, attitude);
        if clear {
            self.log("world/push", &rerun::Clear::flat());
        }
        if let Some(m) = mark {
            self.log(
                "world/push",
                &rerun::Arrows3D::from_vectors([m.vector])
                    .with_origins([m.origin])
                    .with_colors([rerun::Color::from_rgb(220, 30, 160)]),
            );
            self.event(time, &m.text, false);
        }
    }

    pub fn log_calls(&self) -> u64 {
        self.calls
    }

    fn path(&self, p: &str) -> String {
        if self.prefix.is_empty() {
            p.to_string()
        } else {
            format!("{}/{p}", self.prefix)
        }
    }

    fn log<AS: rerun::AsComponents + ?Sized>(&mut self, p: &str, item: &AS) {
        self.calls += 1;
        // A failed log (a sink gone) must not stop the viewer process from draining its inputs.
        let _ = self.rec.log(self.path(p), item);
    }

    fn log_static<AS: rerun::AsComponents + ?Sized>(&mut self, p: &str, item: &AS) {
        self.calls += 1;
        let _ = self.rec.log_static(self.path(p), item);
    }

    fn set_time(&self, sim_time: f64) {
        self.rec.set_duration_secs("sim_time", sim_time);
        let now =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0);
        self.rec.set_timestamp_secs_since_epoch("wall_time", now);
    }

    /// The default layout: the 3D scene beside the attitude curves, with joints, torques and
    /// timing in tabs. In a comparison (prefixes `vtc`/`olc`) each view shows both runs.
    pub fn send_blueprint(&self) -> anyhow::Result<()> {
        use rerun::blueprint::{
            Blueprint, BlueprintActivation, Horizontal, Spatial3DView, Tabs, TextDocumentView, TimePanel,
            TimeSeriesView, Vertical,
        };
        let prefixes: Vec<String> =
            if self.prefix.is_empty() { vec![String::new()] } else { vec!["vtc".into(), "olc".into()] };
        let under = |sub: &str| -> Vec<String> {
            prefixes
                .iter()
                .map(|p| if p.is_empty() { format!("+ /{sub}/**") } else { format!("+ /{p}/{sub}/**") })
                .collect()
        };
        let curves = |title: &str, sub: &str| TimeSeriesView::new(title).with_contents(under(sub));
        let world = Spatial3DView::new("robot (truth) and foot targets").with_contents(under("world"));
        let joints =
            LegId::ALL.map(|leg| curves(&format!("joints {leg}: q and q_d (deg)"), &format!("joints/{leg}")).into());
        let torques = curves("torques (N·m)", "torques");
        let velocity = [
            curves("forward speed (m/s, heading frame): command, estimate, truth", "velocity/vx"),
            curves("sideways speed (m/s, + left): command, estimate, truth", "velocity/vy"),
            curves("yaw rate (deg/s): command, estimate, truth", "velocity/yaw_rate"),
        ];
        let timing = curves("timing (µs)", "timing");
        let mut tabs: Vec<rerun::blueprint::ContainerLike> = velocity.into_iter().map(Into::into).collect();
        tabs.extend(joints);
        tabs.push(torques.into());
        tabs.push(timing.into());
        tabs.push(TextDocumentView::new("the world").with_contents(under("world_description")).into());
        let blueprint = Blueprint::new(Horizontal::new([
            world.into(),
            Vertical::new([
                curves("roll (deg): truth, estimate", "attitude/roll").into(),
                curves("pitch (deg): truth, estimate", "attitude/pitch").into(),
                curves("yaw (deg): truth, estimate, heading commanded", "attitude/yaw").into(),
                Tabs::new(tabs).into(),
            ])
            .into(),
        ]))
        .with_time_panel(TimePanel::new().with_timeline("sim_time"));
        blueprint.send(&self.rec, BlueprintActivation { make_active: true, make_default: true })?;
        Ok(())
    }

    /// Ground grid and the robot's visual geometry, once.
    pub fn log_scene_static(&mut self) -> anyhow::Result<()> {
        self.log_world_static();
        let mut lines = Vec::new();
        for i in 0..=20 {
            let x = -0.5 + 0.1 * i as f32;
            lines.push(vec![[x, -0.5, 0.0], [x, 0.5, 0.0]]);
        }
        for j in 0..=10 {
            let y = -0.5 + 0.1 * j as f32;
            lines.push(vec![[-0.5, y, 0.0], [1.5, y, 0.0]]);
        }
        self.log_static(
            "world/ground",
            &rerun::LineStrips3D::new(lines).with_colors([rerun::Color::from_rgb(170, 170, 170)]),
        );
        let links = self.robot.urdf.links.clone();
        let materials: std::collections::BTreeMap<String, [f32; 4]> = self
            .robot
            .urdf
            .materials
            .iter()
            .filter_map(|m| {
                m.color
                    .as_ref()
                    .map(|c| (m.name.clone(), [c.rgba[0] as f32, c.rgba[1] as f32, c.rgba[2] as f32, c.rgba[3] as f32]))
            })
            .collect();
        for link in &links {
            for (i, visual) in link.visual.iter().enumerate() {
                let pose = origin_pose(&visual.origin);
                let center = v3(&pose.translation.vector);
                let rotation = quat(&pose.rotation);
                let rgba = visual
                    .material
                    .as_ref()
                    .and_then(|m| {
                        m.color
                            .as_ref()
                            .map(|c| [c.rgba[0] as f32, c.rgba[1] as f32, c.rgba[2] as f32, c.rgba[3] as f32])
                            .or_else(|| materials.get(&m.name).copied())
                    })
                    .unwrap_or([0.7, 0.7, 0.7, 1.0]);
                let [r, g, b, a] = rgba.map(|c| (c * 255.0) as u8);
                let color = rerun::Color::from_unmultiplied_rgba(r, g, b, a);
                let p = format!("world/robot/{}/visual/{i}", link.name);
                match &visual.geometry {
                    urdf_rs::Geometry::Box { size } => self.log_static(
                        &p,
                        &rerun::Boxes3D::from_centers_and_sizes(
                            [center],
                            [[size[0] as f32, size[1] as f32, size[2] as f32]],
                        )
                        .with_quaternions([rotation])
                        .with_colors([color])
                        .with_fill_mode(rerun::FillMode::Solid),
                    ),
                    urdf_rs::Geometry::Cylinder { radius, length } | urdf_rs::Geometry::Capsule { radius, length } => {
                        self.log_static(
                            &p,
                            &rerun::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                                .with_centers([center])
                                .with_quaternions([rotation])
                                .with_colors([color])
                                .with_fill_mode(rerun::FillMode::Solid),
                        )
                    }
                    urdf_rs::Geometry::Sphere { radius } => self.log_static(
                        &p,
                        &rerun::Ellipsoids3D::from_centers_and_radii([center], [*radius as f32])
                            .with_colors([color])
                            .with_fill_mode(rerun::FillMode::Solid),
                    ),
                    urdf_rs::Geometry::Mesh { .. } => {
                        // Unsupported or missing files were warned about once (see `mesh_census`).
                        if let Some(VisualMesh::Drawable { path, scale, .. }) = self.robot.visual_mesh(visual) {
                            let Ok(asset) = rerun::Asset3D::from_file_path(&path) else { continue };
                            let asset = if visual.material.is_some() {
                                asset.with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(r, g, b, a))
                            } else {
                                asset
                            };
                            let placed = rerun::Transform3D::from_translation_rotation(center, rotation).with_scale([
                                scale.x as f32,
                                scale.y as f32,
                                scale.z as f32,
                            ]);
                            self.log_static(&p, &placed);
                            self.log_static(&p, &asset);
                        }
                    }
                }
            }
        }
        Ok(())
    }

    pub fn truth(&mut self, t: &Truth) {
        let tick = t.header.tick;
        self.set_time(t.header.sim_time);
        let [x, y, z, w] = t.body_attitude_xyzw;
        let attitude = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        self.log_pushes(t, &attitude);
        if tick.is_multiple_of(self.curve_every) {
            let (roll, pitch, yaw) = attitude.euler_angles();
            self.log("attitude/roll/truth", &rerun::Scalars::single(roll.to_degrees()));
            self.log("attitude/pitch/truth", &rerun::Scalars::single(pitch.to_degrees()));
            self.log("attitude/yaw/truth", &rerun::Scalars::single(yaw.to_degrees()));
            let [vx, vy] = in_heading_frame(yaw, t.body_linear_velocity);
            self.log("velocity/vx/truth", &rerun::Scalars::single(vx));
            self.log("velocity/vy/truth", &rerun::Scalars::single(vy));
            self.log("velocity/yaw_rate/truth", &rerun::Scalars::single(t.body_angular_velocity[2].to_degrees()));
        }
        if tick.is_multiple_of(self.frame_every) {
            let body = Isometry3::from_parts(Translation3::from(Vector3::from(t.body_position)), attitude);
            for (link, pose) in self.robot.link_poses(&body, &t.joint_angles) {
                self.log(
                    &format!("world/robot/{link}"),
                    &rerun::Transform3D::from_translation_rotation(v3(&pose.translation.vector), quat(&pose.rotation)),
                );
            }
            if let Some((mass, offset)) = self.world.as_ref().map(|w| w.payload).filter(|(m, _)| *m > 0.0) {
                let at = body * nalgebra::Point3::from(Vector3::from(offset));
                // A sphere of water's density: its size says how heavy it is.
                let radius = (3.0 * mass / (4.0 * std::f64::consts::PI * 1000.0)).cbrt() as f32;
                self.log(
                    "world/payload",
                    &rerun::Points3D::new([[at.x as f32, at.y as f32, at.z as f32]])
                        .with_radii([radius])
                        .with_colors([rerun::Color::from_rgb(230, 170, 30)]),
                );
            }
            let feet: Vec<[f32; 3]> =
                t.foot_positions.iter().map(|f| [f[0] as f32, f[1] as f32, f[2] as f32]).collect();
            let colors: Vec<rerun::Color> =
                t.foot_normal_forces
                    .iter()
                    .map(|f| {
                        if *f > 1.0 {
                            rerun::Color::from_rgb(40, 180, 60)
                        } else {
                            rerun::Color::from_rgb(200, 60, 40)
                        }
                    })
                    .collect();
            self.log("world/feet/actual", &rerun::Points3D::new(feet).with_colors(colors).with_radii([0.008f32]));
            if tick.is_multiple_of(self.frame_every * 10) {
                // The last TRAIL_POINTS points only: the whole path re-logged at 10 Hz would make
                // the recording grow with the square of the run length.
                if self.trail.len() == TRAIL_POINTS {
                    self.trail.remove(0);
                }
                self.trail.push([t.body_position[0] as f32, t.body_position[1] as f32, t.body_position[2] as f32]);
                let trail = self.trail.clone();
                self.log(
                    "world/body_trail",
                    &rerun::LineStrips3D::new([trail]).with_colors([rerun::Color::from_rgb(60, 90, 200)]),
                );
            }
            for (i, leg) in LegId::ALL.iter().enumerate() {
                for (k, joint) in JOINTS.iter().enumerate() {
                    let q = t.joint_angles[i * 3 + k].to_degrees();
                    self.log(&format!("joints/{leg}/{joint}/q"), &rerun::Scalars::single(q));
                    let tau = t.applied_torques[i * 3 + k];
                    self.log(&format!("torques/{leg}/{joint}"), &rerun::Scalars::single(tau));
                }
            }
        }
        if self.last_truth_send_ns.len() == 64 {
            self.last_truth_send_ns.pop_front();
        }
        self.last_truth_send_ns.push_back((tick, t.header.send_time_ns));
        self.last_truth = Some(*t);
    }

    pub fn estimate(&mut self, e: &Estimate) {
        if !e.header.tick.is_multiple_of(self.curve_every) {
            return;
        }
        self.set_time(e.header.sim_time);
        let [r, p, y] = e.roll_pitch_yaw;
        self.log("attitude/roll/estimate", &rerun::Scalars::single(r.to_degrees()));
        self.log("attitude/pitch/estimate", &rerun::Scalars::single(p.to_degrees()));
        self.log("attitude/yaw/estimate", &rerun::Scalars::single(y.to_degrees()));
        let [vx, vy] = in_heading_frame(y, e.body_velocity);
        self.log("velocity/vx/estimate", &rerun::Scalars::single(vx));
        self.log("velocity/vy/estimate", &rerun::Scalars::single(vy));
        // The body rate about its own z: within a degree's cosine of the yaw rate on a level body.
        self.log("velocity/yaw_rate/estimate", &rerun::Scalars::single(e.angular_rate[2].to_degrees()));
    }

    pub fn setpoint(&mut self, s: &Setpoint) {
        if s.header.tick.is_multiple_of(self.curve_every) {
            // What the planner steps with (the command ramped and within the legs' reach), and
            // the heading its posture loop holds.
            self.set_time(s.header.sim_time);
            self.log("velocity/vx/command", &rerun::Scalars::single(s.body_velocity[0]));
            self.log("velocity/vy/command", &rerun::Scalars::single(s.body_velocity[1]));
            self.log("velocity/yaw_rate/command", &rerun::Scalars::single(s.body_velocity[2].to_degrees()));
            self.log("attitude/yaw/command", &rerun::Scalars::single(s.heading.to_degrees()));
        }
        if !s.header.tick.is_multiple_of(self.frame_every) {
            return;
        }
        self.set_time(s.header.sim_time);
        for (i, leg) in LegId::ALL.iter().enumerate() {
            for (k, joint) in JOINTS.iter().enumerate() {
                self.log(
                    &format!("joints/{leg}/{joint}/q_d"),
                    &rerun::Scalars::single(s.q_desired[i * 3 + k].to_degrees()),
                );
            }
        }
        // Foot targets are in the body frame: place them with the truth pose of the same tick.
        if let Some(t) = self.last_truth.filter(|t| t.header.tick == s.header.tick) {
            let [x, y, z, w] = t.body_attitude_xyzw;
            let body = Isometry3::from_parts(
                Translation3::from(Vector3::from(t.body_position)),
                UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
            );
            let targets: Vec<[f32; 3]> =
                s.foot_targets.iter().map(|f| v3(&(body * nalgebra::Point3::from(Vector3::from(*f))).coords)).collect();
            self.log(
                "world/feet/target",
                &rerun::Points3D::new(targets)
                    .with_colors([rerun::Color::from_rgb(240, 200, 40)])
                    .with_radii([0.005f32]),
            );
            // Where the swing feet are planned to land (the foot placement's choice), as rings on
            // the ground beside the targets: a stance foot's is its target, so only swings.
            let landings: Vec<[f32; 3]> = (0..4)
                .filter(|&i| s.swing[i] != 0)
                .map(|i| v3(&(body * nalgebra::Point3::from(Vector3::from(s.foot_landings[i]))).coords))
                .collect();
            self.log(
                "world/feet/landing",
                &rerun::Points3D::new(landings)
                    .with_colors([rerun::Color::from_rgb(40, 200, 240)])
                    .with_radii([0.012f32]),
            );
        }
    }

    pub fn command(&mut self, c: &Command) {
        if !c.header.tick.is_multiple_of(self.frame_every) {
            return;
        }
        // Latency Sensors → Command ≈ Command send time − Truth send time of the same tick
        // (physics sends Truth right before Sensors).
        if let Some(&(_, sent)) = self.last_truth_send_ns.iter().find(|(tick, _)| *tick == c.header.tick) {
            self.set_time(c.header.sim_time);
            let latency_us = c.header.send_time_ns.saturating_sub(sent) as f64 / 1e3;
            self.log("timing/latency_us", &rerun::Scalars::single(latency_us));
        }
    }

    pub fn telemetry(&mut self, t: &Telemetry) {
        self.set_time(t.header.sim_time);
        let name: String = t.service.iter().take_while(|&&b| b != 0).map(|&b| b as char).collect();
        self.log(&format!("timing/{name}/compute_us"), &rerun::Scalars::single(t.compute_ns as f64 / 1e3));
    }

    pub fn event(&mut self, sim_time: f64, text: &str, warning: bool) {
        self.set_time(sim_time);
        let level = if warning { rerun::TextLogLevel::WARN } else { rerun::TextLogLevel::INFO };
        self.log("events", &rerun::TextLog::new(text).with_level(level));
    }
}

/// A world-frame horizontal velocity in the heading frame of yaw `yaw` (rad): (forward, left), m/s.
fn in_heading_frame(yaw: f64, v: [f64; 3]) -> [f64; 2] {
    let (sin, cos) = yaw.sin_cos();
    [cos * v[0] + sin * v[1], -sin * v[0] + cos * v[1]]
}
