//! The URDF's links grouped into the rigid bodies both engines simulate: each movable joint's
//! child link, and the root, starts a group; a link fixed below another joins its group. The
//! engines build one body per group ([`crate::sim`] in rapier, [`crate::mjcf`] in MuJoCo), so
//! that they simulate the same bodies by construction.

use std::collections::BTreeMap;

/// Which group each link is in, and the fixed joints between.
pub struct LinkGroups<'a> {
    by_child: BTreeMap<&'a str, &'a urdf_rs::Joint>,
}

impl<'a> LinkGroups<'a> {
    pub fn new(urdf: &'a urdf_rs::Robot) -> Self {
        LinkGroups { by_child: urdf.joints.iter().map(|j| (j.child.link.as_str(), j)).collect() }
    }

    /// The group `link` is in (its first link's name) and the origins of the fixed joints from
    /// that link down to `link`, nearest to `link` first: the link's pose in the group's frame
    /// is `origins[n−1] · … · origins[0]`, composed by the caller in its own pose type.
    pub fn group_of(&self, link: &'a str) -> (&'a str, Vec<&'a urdf_rs::Pose>) {
        let mut origins = Vec::new();
        let mut current = link;
        while let Some(joint) = self.by_child.get(current) {
            if joint.joint_type != urdf_rs::JointType::Fixed {
                break;
            }
            origins.push(&joint.origin);
            current = joint.parent.link.as_str();
        }
        (current, origins)
    }
}

/// Whether `link`'s own collision geometry is kept: a foot link whose geometry is not a sphere
/// gives way to the contact sphere the engine adds at the foot point (a box or a mesh corner
/// would otherwise touch the ground first, beside the sphere that measures the foot's contact).
pub fn keeps_own_geometry(robot: &quadvtc_shared::robot::RobotModel, link: &str) -> bool {
    !robot.legs.iter().any(|l| !l.foot_is_sphere && l.foot_link == link)
}

/// The radius of the contact sphere an engine adds at `leg`'s foot point (a foot without a sphere
/// of its own), m: the loader's, sized from the foot's geometry, or the config's
/// `robot.foot_radius_mm`; an error naming the leg when there is neither.
pub fn foot_sphere_radius(
    robot: &quadvtc_shared::robot::RobotModel,
    leg: &quadvtc_shared::robot::LegModel,
) -> Result<f64, String> {
    if leg.foot_radius.is_nan() || leg.foot_radius <= 0.0 {
        return Err(format!(
            "{}: leg {}: the foot below joint '{}' has no collision geometry the physics can size a contact sphere from (a sphere, box, cylinder, capsule or STL mesh); set robot.foot_radius_mm in the config",
            robot.source.display(),
            leg.id,
            leg.joint_names[2]
        ));
    }
    Ok(leg.foot_radius)
}
