//! The crowd beside the user's dog and which dog the views show: its size,
//! behaviour and spawn radius, the selection, and what the panels read of it.

use anyhow::Context as _;
use controller::{Behaviour, Character, Crowd, CrowdReport, CrowdSettings};

use super::{MAX_CROWD, Selection, Sim};

impl Sim {
    /// The crowd's animation budget: network and apply time a frame (ms).
    pub fn set_crowd_budget_ms(&mut self, ms: f32) -> anyhow::Result<()> {
        let lod = controller::LodSettings { budget_ms: Some(ms), ..self.crowd.settings().lod.clone() };
        self.crowd.set_lod(lod).context("the crowd's animation budget")
    }

    /// Threads the crowd's step runs on.
    pub fn set_crowd_threads(&mut self, threads: usize) -> anyhow::Result<()> {
        self.crowd.set_threads(threads).context("the crowd's threads")
    }

    /// The dog the views show.
    pub fn selection(&self) -> Selection {
        self.selection
    }

    /// The selected dog (the user's when the selection no longer exists).
    pub fn watched(&self) -> &Character {
        watched_in(&self.character, &self.crowd, self.selection)
    }

    /// Shows another dog in the views (a crowd index that does not exist
    /// selects the user's dog). The histories start over: they are one
    /// dog's. Returns whether the selection changed.
    pub fn select(&mut self, selection: Selection) -> bool {
        let selection = match selection {
            Selection::Crowd(i) if i >= self.crowd.len() => Selection::User,
            s => s,
        };
        if selection == self.selection {
            return false;
        }
        self.selection = selection;
        // The watched dog steps every frame whatever the budget.
        self.crowd.set_selected(match selection {
            Selection::Crowd(i) => Some(i),
            Selection::User => None,
        });
        self.history.clear();
        self.footfalls.clear();
        true
    }

    /// Grows or shrinks the crowd to `dogs`, new dogs spawning around the
    /// user's dog; a selected dog that goes away hands the views back to
    /// the user's dog.
    pub fn set_crowd_size(&mut self, dogs: usize) -> anyhow::Result<()> {
        if dogs > MAX_CROWD {
            anyhow::bail!("a crowd of {dogs} dogs: at most {MAX_CROWD}");
        }
        self.crowd.resize(dogs, self.character.root_position()).with_context(|| format!("a crowd of {dogs} dogs"))?;
        if let Selection::Crowd(i) = self.selection
            && i >= dogs
        {
            self.select(Selection::User);
        }
        Ok(())
    }

    /// Spawns the crowd anew around the user's dog (same number of dogs).
    pub fn respawn_crowd(&mut self) -> anyhow::Result<()> {
        let dogs = self.crowd.len();
        let selection = self.selection;
        self.crowd.resize(0, self.character.root_position())?;
        self.set_crowd_size(dogs)?;
        self.select(selection);
        Ok(())
    }

    pub fn set_crowd_behaviour(&mut self, behaviour: Behaviour) {
        self.crowd.set_behaviour(behaviour);
    }

    /// New dogs appear this close to the user's dog (m).
    pub fn set_crowd_spawn_radius_m(&mut self, radius_m: f32) {
        self.crowd.set_spawn_radius_m(radius_m);
    }

    /// Where the camera is: the crowd's levels of detail count distance from it.
    pub fn set_viewpoint(&mut self, eye: Option<glam::Vec3>) {
        self.crowd.set_viewpoint(eye);
    }

    /// Dogs besides the user's.
    pub fn crowd_len(&self) -> usize {
        self.crowd.len()
    }

    /// The crowd's dogs, in the order the Crowd panel numbers them.
    pub fn crowd_dogs(&self) -> &[Character] {
        self.crowd.dogs()
    }

    /// The crowd's behaviour, spawn radius and levels of detail.
    pub fn crowd_settings(&self) -> &CrowdSettings {
        self.crowd.settings()
    }

    /// The crowd's last step (timings, levels of detail, rejected frames).
    pub fn crowd_report(&self) -> &CrowdReport {
        &self.crowd_report
    }
}

/// The dog `selection` names: `user`, or a dog of `crowd` (`user` when it does not exist).
pub(super) fn watched_in<'a>(user: &'a Character, crowd: &'a Crowd, selection: Selection) -> &'a Character {
    match selection {
        Selection::Crowd(i) => crowd.dogs().get(i).unwrap_or(user),
        Selection::User => user,
    }
}
