//! The MANN dog by name: its joints' indices into [`MANN_JOINTS`], and its
//! four legs. [`LEGS`] is the one table of the paws' order (left fore,
//! right fore, left hind, right hind: the order of every per-paw array —
//! contact labels, `Character::contacts`, the synthesiser's takes), their
//! names and their joints; [`PAWS`] and [`PAW_SITES`] are views of it.

use super::MANN_JOINTS;

pub const HIPS: usize = 0;
pub const SPINE: usize = 1;
pub const SPINE1: usize = 2;
pub const NECK: usize = 3;
pub const HEAD: usize = 4;
pub const HEAD_SITE: usize = 5;
pub const LEFT_SHOULDER: usize = 6;
pub const LEFT_ARM: usize = 7;
pub const LEFT_FORE_ARM: usize = 8;
pub const LEFT_HAND: usize = 9;
pub const LEFT_HAND_SITE: usize = 10;
pub const RIGHT_SHOULDER: usize = 11;
pub const RIGHT_ARM: usize = 12;
pub const RIGHT_FORE_ARM: usize = 13;
pub const RIGHT_HAND: usize = 14;
pub const RIGHT_HAND_SITE: usize = 15;
pub const LEFT_UP_LEG: usize = 16;
pub const LEFT_LEG: usize = 17;
pub const LEFT_FOOT: usize = 18;
pub const LEFT_FOOT_SITE: usize = 19;
pub const RIGHT_UP_LEG: usize = 20;
pub const RIGHT_LEG: usize = 21;
pub const RIGHT_FOOT: usize = 22;
pub const RIGHT_FOOT_SITE: usize = 23;
pub const TAIL: usize = 24;
pub const TAIL1: usize = 25;
pub const TAIL1_SITE: usize = 26;

/// One leg of the MANN skeleton: joint indices into [`MANN_JOINTS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Leg {
    /// `"left fore"`, `"right fore"`, `"left hind"` or `"right hind"`.
    pub name: &'static str,
    /// `"fore L"`, `"fore R"`, `"hind L"` or `"hind R"`: the label of a
    /// narrow column or row (the app's footfall diagram).
    pub short_name: &'static str,
    /// The chain's fixed top joint: the shoulder (`LeftArm`) or the hip (`LeftUpLeg`).
    pub top: usize,
    /// The joint that bends: the elbow (`LeftForeArm`) or the knee (`LeftLeg`).
    pub mid: usize,
    /// The wrist (`LeftHand`) or the hock (`LeftFoot`).
    pub low: usize,
    /// The paw site (`LeftHandSite`, `LeftFootSite`): the end of the foot segment.
    pub site: usize,
}

impl Leg {
    /// `[top, mid, low, site]`.
    pub const fn chain(&self) -> [usize; 4] {
        [self.top, self.mid, self.low, self.site]
    }

    /// The paw site's joint name.
    pub const fn site_name(&self) -> &'static str {
        MANN_JOINTS[self.site]
    }

    /// A fore leg (its top joint hangs from the shoulder blade, not the pelvis).
    pub const fn is_fore(&self) -> bool {
        self.top < LEFT_UP_LEG
    }
}

/// The four legs, in the paws' one order: left fore, right fore, left
/// hind, right hind.
pub const LEGS: [Leg; 4] = [
    Leg {
        name: "left fore",
        short_name: "fore L",
        top: LEFT_ARM,
        mid: LEFT_FORE_ARM,
        low: LEFT_HAND,
        site: LEFT_HAND_SITE,
    },
    Leg {
        name: "right fore",
        short_name: "fore R",
        top: RIGHT_ARM,
        mid: RIGHT_FORE_ARM,
        low: RIGHT_HAND,
        site: RIGHT_HAND_SITE,
    },
    Leg {
        name: "left hind",
        short_name: "hind L",
        top: LEFT_UP_LEG,
        mid: LEFT_LEG,
        low: LEFT_FOOT,
        site: LEFT_FOOT_SITE,
    },
    Leg {
        name: "right hind",
        short_name: "hind R",
        top: RIGHT_UP_LEG,
        mid: RIGHT_LEG,
        low: RIGHT_FOOT,
        site: RIGHT_FOOT_SITE,
    },
];

/// The paw sites' joint indices, in [`LEGS`] order.
pub const PAWS: [usize; 4] = [LEGS[0].site, LEGS[1].site, LEGS[2].site, LEGS[3].site];

/// The paw sites' joint names, in [`LEGS`] order (as in CSV headers and
/// glTF joint lookups).
pub const PAW_SITES: [&str; 4] = [LEGS[0].site_name(), LEGS[1].site_name(), LEGS[2].site_name(), LEGS[3].site_name()];

/// The joint indices of the paw sites in `names` (a model's or a file's
/// joint list), in [`LEGS`] order; `None` for a site it lacks.
pub fn find_paw_sites(names: &[&str]) -> [Option<usize>; 4] {
    PAW_SITES.map(|n| names.iter().position(|m| *m == n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Skeleton;

    #[test]
    fn legs_are_chains_of_the_mann_skeleton() {
        let sk = Skeleton::mann();
        for leg in LEGS {
            let [top, mid, low, site] = leg.chain();
            assert_eq!(sk.parents[mid], Some(top), "{}", leg.name);
            assert_eq!(sk.parents[low], Some(mid), "{}", leg.name);
            assert_eq!(sk.parents[site], Some(low), "{}", leg.name);
            assert!(sk.names[site].ends_with("Site"));
        }
        assert_eq!(PAWS, [LEFT_HAND_SITE, RIGHT_HAND_SITE, LEFT_FOOT_SITE, RIGHT_FOOT_SITE]);
        assert_eq!(PAW_SITES, ["LeftHandSite", "RightHandSite", "LeftFootSite", "RightFootSite"]);
        assert_eq!(LEGS.map(|l| l.is_fore()), [true, true, false, false]);
        let names: Vec<&str> = MANN_JOINTS.iter().rev().copied().collect();
        assert_eq!(find_paw_sites(&names), [Some(16), Some(11), Some(7), Some(3)]);
        assert_eq!(find_paw_sites(&["Hips"]), [None; 4]);
    }
}
