//! The derivation's constants (the settings `quadvtc tune` searches) and the two rules that
//! look at the robot's effort limits: how high it stands, and how close to the damping's
//! stability limit it is damped (docs/robots.md, "The effort rules").

use crate::config::{Config, Engine};
use crate::paper::posture::{joint_targets, NominalStance};
use crate::robot::RobotModel;
use nalgebra::Rotation3;

/// The derivation's constants, the same for every robot: the settings `quadvtc tune` searches
/// over (`crate::run::tune`), as factors of what they scale.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rules {
    /// The stance time in units of the body's pendulum time `√(h/g)`.
    pub stance_per_pendulum_time: f64,
    /// The step height per stance height.
    pub step_height_per_stance_height: f64,
    /// The stance height per leg length `L2 + L3` (plus the hip axis's drop).
    pub stance_height_per_leg: f64,
    /// A factor on the joint stiffness rule.
    pub stiffness_factor: f64,
    /// A factor on the joint damping rule, after its cap (`I/dt`).
    pub damping_factor: f64,
    /// `control.stance_load`: the share of the weight carried by feed-forward.
    pub stance_load: f64,
    /// The most of a hip's or knee's effort limit the trot's stance load may take: a stance
    /// that would take more is raised (the legs straightened) until it takes no more
    /// ([`Rules::body_height`]).
    pub max_stance_effort_share: f64,
}

impl Default for Rules {
    /// Step height from a sweep over six robots (docs/robots.md), inside the range that walked
    /// every one; the stance time from `quadvtc tune`'s on eight, which found 1.0 no worse than
    /// 1.2 on any and better on six, and the robustness maps of five better on 44 of 70 axes
    /// and worse on 6 (docs/robots.md, "The stance time rule"); the stance height of the
    /// paper's check pose (hip 30°, knee −60°: `L·cos 30°`).
    fn default() -> Self {
        Rules {
            stance_per_pendulum_time: 1.0,
            step_height_per_stance_height: 0.12,
            stance_height_per_leg: 30f64.to_radians().cos(),
            stiffness_factor: 1.0,
            damping_factor: 1.0,
            stance_load: 1.0,
            // The heavy trunk (docs/robots.md) walked 74 % at a knee share of 105 %, 87 % at 88 %,
            // 92 % at 71 %; no other robot's stance takes more than 54 %.
            max_stance_effort_share: 0.8,
        }
    }
}

/// An effort limit this many times the weight's torque `m·g·L` is no motor's (Solo-12's URDF:
/// 1000 N·m, 127 times; every other robot tried: 0.13–0.62 times).
pub const UNBOUNDED_EFFORT_PER_WEIGHT_TORQUE: f64 = 5.0;
/// The share of the `I/dt` cap a robot with such limits is damped at.
pub const UNBOUNDED_DAMPING_CAP_SHARE: f64 = 0.5;

/// The smallest effort limit as a multiple of the weight's torque `m·g·L` (L the shortest leg
/// `L2 + L3`).
pub fn effort_per_weight_torque(robot: &RobotModel) -> f64 {
    let leg = robot.legs.iter().map(|l| l.lengths.l2 + l.lengths.l3).fold(f64::INFINITY, f64::min);
    robot.min_effort_limit() / (robot.total_mass * crate::control::stance_load::GRAVITY * leg)
}

/// The share of the `I/dt` damping cap the rules go to. At the cap the delayed damping law is at
/// its stability limit; a real motor's effort limit bounds the oscillation there, and those
/// robots walked and withstood more at the cap than at half of it (docs/robots.md, "The damping
/// cap"). Limits no motor has bound nothing: Solo-12 diverged under rapier in 142 of 338 map
/// trials at the cap and 3 of 159 at half, and withstood pushes of 0.66–0.75 instead of 0.28.
pub fn damping_cap_share(robot: &RobotModel) -> f64 {
    if effort_per_weight_torque(robot) > UNBOUNDED_EFFORT_PER_WEIGHT_TORQUE {
        UNBOUNDED_DAMPING_CAP_SHARE
    } else {
        1.0
    }
}

/// MuJoCo's armature (each joint's reflected rotor inertia, kg·m²) for joints damped at `damping`
/// (N·m·s/rad) by a law one control period `dt` late: the inertia that keeps that law at half
/// its stability limit, `damping·dt / (I + a) ≤ 1/2`, whatever the link's own `I`. A URDF
/// carries no rotor; without one MuJoCo's feet chatter under the delayed damping
/// (docs/engines.md, "Armature"). On Go1 it gives 0.0112, beside the 0.01 of MuJoCo Menagerie's
/// hand-made Go1 model.
pub fn armature_for_damping(damping: f64, dt: f64) -> f64 {
    2.0 * damping * dt
}

/// The moment of inertia about its axis of each joint role's lightest joint over the four legs
/// (side swing, hip, knee: everything the joint moves), in the nominal stance `body_height` (m)
/// below the hips, kg·m². A joint the URDF gives no inertia reads 0.
pub fn lightest_joint_inertia(robot: &RobotModel, body_height: f64) -> [f64; 3] {
    let stance = NominalStance::below_hips(robot, body_height);
    let q0 = joint_targets(robot, body_height, &Rotation3::identity(), &stance.feet)
        .map(|q| robot.urdf_angles(&q))
        .unwrap_or([0.0; 12]);
    let mut lightest = [f64::INFINITY; 3];
    for leg in &robot.legs {
        for (role, joint) in leg.joint_names.iter().enumerate() {
            lightest[role] = lightest[role].min(robot.inertia_about_joint(joint, &q0));
        }
    }
    lightest
}

/// The stability limit of a damping law one control period late on `config`'s robot, per role
/// (side swing, hip, knee), N·m·s/rad: `(I + a)/dt`, `I` the role's lightest joint
/// ([`lightest_joint_inertia`]), `a` MuJoCo's armature (rapier has none), `dt` the control period.
/// Past it a leg with its foot off the ground is no longer damped. Infinite for a role whose
/// joints the URDF gives no inertia.
pub fn damping_limit(robot: &RobotModel, config: &Config) -> [f64; 3] {
    let armature = if config.physics.engine == Engine::Mujoco { config.physics.armature } else { 0.0 };
    lightest_joint_inertia(robot, config.body_height).map(|i| {
        if i > 0.0 && i.is_finite() {
            (i + armature) / config.dt()
        } else {
            f64::INFINITY
        }
    })
}

/// The damping gains `kd` (N·m·s/rad, per role: side swing, hip, knee) of the law that `field`
/// names (`control.vtc.kd`) that are past [`damping_limit`]. The paper's 0.3 against the shipped
/// robot's 0.243 rocked its stands for up to 1.6 s, until a stand on command damped at most at
/// the limit (`control.stand_kd_max`; docs/control.md, "How soon a stand is at rest"). One line for each gain past it,
/// naming the field, the value and the limit.
pub fn damping_past_its_limit(robot: &RobotModel, config: &Config, field: &str, kd: &[f64; 3]) -> Vec<String> {
    let limit = damping_limit(robot, config);
    let mut lines = Vec::new();
    for (role, name) in ["side swing", "hip", "knee"].into_iter().enumerate() {
        if kd[role] > limit[role] {
            lines.push(format!(
                "{field}[{role}] = {} N·m·s/rad ({name}) is above {:.3}, the lightest {name} joint's (I + armature)/dt: the damping, one control period late, no longer damps a leg with its foot off the ground; a stand on command damps at the limit (docs/robots.md, \"The damping cap\")",
                kd[role], limit[role]
            ));
        }
    }
    lines
}

/// How far a stance is straightened at a time, and the straightest it is made (the thigh's angle
/// from the vertical in the paper's pose `h = L·cos θ`).
const STANCE_RAISE_STEP_DEG: f64 = 5.0;
const STRAIGHTEST_STANCE_DEG: f64 = 15.0;

/// The stance height the rules chose, and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceHeight {
    /// m.
    pub body_height: f64,
    /// The stance height per leg it stands at (the rules' own, or raised).
    pub per_leg: f64,
    /// Whether it was raised from the rules' `stance_height_per_leg` for the effort limits.
    pub raised: bool,
    /// The trot stance load's share of each role's effort limit (side swing, hip, knee) there;
    /// `None` if the stance is out of the legs' reach.
    pub effort_share: Option<[f64; 3]>,
}

impl Rules {
    /// The stance height these rules give `robot`, m: the leg `L2 + L3` (the shortest leg's)
    /// times the factor, plus the hip axis's drop below the side-swing axis (a1 > 0 stands the
    /// body higher by as much); raised in steps of 5° of the thigh while the trot's stance load
    /// would take more than `max_stance_effort_share` of a hip's or knee's effort limit, up to
    /// `L·cos 15°`. Straighter legs carry the weight with less knee torque; the side swing's
    /// share (the foot's lateral offset) does not depend on the height.
    pub fn stance(&self, robot: &RobotModel) -> StanceHeight {
        let leg = robot.legs.iter().map(|l| l.lengths.l2 + l.lengths.l3).fold(f64::INFINITY, f64::min);
        let hip_drop = robot.legs.iter().map(|l| l.lengths.a1).fold(f64::INFINITY, f64::min);
        let at = |per_leg: f64| {
            let body_height = hip_drop + leg * per_leg;
            let effort_share = crate::control::stance_load::trot_stance_effort_share(robot, body_height);
            (body_height, effort_share)
        };
        let too_much = |share: Option<[f64; 3]>| share.is_some_and(|s| s[1].max(s[2]) > self.max_stance_effort_share);
        let (body_height, effort_share) = at(self.stance_height_per_leg);
        let mut chosen = StanceHeight { body_height, per_leg: self.stance_height_per_leg, raised: false, effort_share };
        let mut angle = self.stance_height_per_leg.clamp(-1.0, 1.0).acos().to_degrees();
        while too_much(chosen.effort_share) && angle > STRAIGHTEST_STANCE_DEG {
            angle = (angle - STANCE_RAISE_STEP_DEG).max(STRAIGHTEST_STANCE_DEG);
            let per_leg = angle.to_radians().cos();
            let (body_height, effort_share) = at(per_leg);
            chosen = StanceHeight { body_height, per_leg, raised: true, effort_share };
        }
        chosen
    }

    /// The stance height these rules give `robot`, m ([`Rules::stance`]).
    pub fn body_height(&self, robot: &RobotModel) -> f64 {
        self.stance(robot).body_height
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::derived::DerivedConfig;
    use std::path::{Path, PathBuf};

    fn shipped_urdf() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")
    }

    /// The stance is raised only while a hip or knee would carry more than the limit, 5° of the
    /// thigh at a time, to 15° at most; the knee's share falls as the legs straighten.
    #[test]
    fn the_stance_is_straightened_only_past_the_effort_share() {
        let robot = RobotModel::from_urdf_file(&shipped_urdf()).unwrap();
        let paper = Rules::default().stance(&robot);
        assert!(!paper.raised && paper.per_leg == 30f64.to_radians().cos());
        let knee = paper.effort_share.unwrap()[2];
        assert!((0.15..0.3).contains(&knee), "the shipped knee carries {knee}");
        // A limit just under the shipped knee's share: one step, to 25°.
        let one = Rules { max_stance_effort_share: knee - 1e-3, ..Rules::default() }.stance(&robot);
        assert!(one.raised && (one.per_leg - 25f64.to_radians().cos()).abs() < 1e-12, "{one:?}");
        assert!(one.effort_share.unwrap()[2] < knee && one.body_height > paper.body_height);
        // A limit nothing meets: as straight as the rule goes, and no further.
        let most = Rules { max_stance_effort_share: 0.0, ..Rules::default() }.stance(&robot);
        assert!((most.per_leg - 15f64.to_radians().cos()).abs() < 1e-12, "{most:?}");
        assert_eq!(Rules::default().body_height(&robot), paper.body_height);
    }

    /// Effort limits no motor has (here the shipped robot's, a thousand times over) halve the
    /// damping cap, and only they: every derived damping is at its cap.
    #[test]
    fn limits_no_motor_has_halve_the_damping_cap() {
        let mut robot = RobotModel::from_urdf_file(&shipped_urdf()).unwrap();
        let kd = |robot: &RobotModel| {
            let d = DerivedConfig::for_robot(robot, &shipped_urdf()).unwrap();
            d.load(Path::new("(test)")).unwrap().vtc.kd
        };
        let at_cap = kd(&robot);
        assert!((effort_per_weight_torque(&robot) - 2.4 / (1.885 * 9.81 * 0.22)).abs() < 1e-3);
        assert_eq!(damping_cap_share(&robot), 1.0);
        for leg in &mut robot.legs {
            leg.effort_limit = leg.effort_limit.map(|e| e * 1000.0);
        }
        assert_eq!(damping_cap_share(&robot), UNBOUNDED_DAMPING_CAP_SHARE);
        let halved = kd(&robot);
        for (h, c) in halved.iter().zip(at_cap) {
            // Both are rounded to three significant digits.
            assert!((h - 0.5 * c).abs() <= 5e-3 * c, "{halved:?} against {at_cap:?}");
        }
    }

    /// The armature holds the derived damping at half the delayed law's limit, `kd·dt/a = 1/2`,
    /// so below it on the lightest link too; a tuned factor on the damping leaves the robot's
    /// rotors as they are.
    #[test]
    fn the_armature_holds_the_derived_damping_at_half_its_limit_and_ignores_a_tuned_factor() {
        let robot = RobotModel::from_urdf_file(&shipped_urdf()).unwrap();
        let config = |rules: &Rules| {
            let d = DerivedConfig::for_robot_with(&robot, &shipped_urdf(), rules).unwrap();
            d.load(Path::new("(test)")).unwrap()
        };
        let derived = config(&Rules::default());
        let (kd, dt, a) = (derived.vtc.kd[0], 1e-3, derived.physics.armature);
        assert!((kd * dt / a - 0.5).abs() < 1e-3, "kd {kd}, armature {a}");
        let lightest = robot
            .legs
            .iter()
            .flat_map(|l| l.joint_names.iter())
            .map(|j| robot.inertia_about_joint(j, &[0.0; 12]))
            .fold(f64::INFINITY, f64::min);
        assert!(lightest > 0.0 && kd * dt / (lightest + a) < 0.5, "I {lightest}");
        let tuned = config(&Rules { damping_factor: 0.5, ..Rules::default() });
        assert_eq!((tuned.physics.armature, tuned.vtc.kd[0]), (a, (0.5 * kd * 1e3).round() / 1e3));
    }

    /// The paper's config damps the shipped robot's knees at 0.3, past their `I/dt` (the cap the
    /// derivation gives that robot, 0.243): one warning, naming the field, the value and the
    /// limit. Below it, or with MuJoCo's armature adding to `I`, none.
    #[test]
    fn damping_past_the_delayed_laws_limit_is_named() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
        let robot = config.load_robot().unwrap();
        let derived = DerivedConfig::for_robot(&robot, &shipped_urdf()).unwrap().load(Path::new("(test)")).unwrap();
        let cap = derived.vtc.kd[2];
        assert!((cap - 0.243).abs() < 1e-9, "the derived knee damping is the cap: {cap}");
        let lightest = lightest_joint_inertia(&robot, config.body_height);
        assert!(lightest[2] < lightest[0] && lightest[2] < lightest[1], "the knee is the lightest: {lightest:?}");
        let lines = damping_past_its_limit(&robot, &config, "control.vtc.kd", &config.vtc.kd);
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(lines[0].starts_with("control.vtc.kd[2] = 0.3 N·m·s/rad (knee) is above 0.243"), "{lines:?}");
        assert!(damping_past_its_limit(&robot, &config, "control.vtc.kd", &[0.24; 3]).is_empty());
        config.physics.engine = Engine::Mujoco;
        assert_eq!(config.physics.armature, 0.001);
        assert!(damping_past_its_limit(&robot, &config, "control.vtc.kd", &config.vtc.kd).is_empty());
        assert_eq!(damping_past_its_limit(&robot, &config, "control.vtc.kd", &[1.3; 3]).len(), 1);
    }
}
