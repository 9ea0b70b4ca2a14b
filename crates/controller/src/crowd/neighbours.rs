//! The steering's neighbour search: a uniform grid over the world whose
//! cells are as wide as the steering looks ([`STEERING_REACH_M`]), so every
//! dog it can react to stands in the 3 × 3 cells around it: about n·k
//! work a frame instead of n². Read-only once built, so the steering of
//! many dogs can query it from several threads.

use glam::Vec2;

use crate::steering::{DogState, STEERING_REACH_M, WorldBound};

/// Cells a little wider than the steering's reach: a dog within reach is
/// at most one cell away along each axis.
const CELL_M: f32 = STEERING_REACH_M * 1.01;

/// The grid's working memory (kept allocated between frames).
#[derive(Debug, Default)]
pub(super) struct NeighbourGrid {
    /// Cells along each axis.
    side: usize,
    half_m: f32,
    /// Each cell's first entry in `dogs` (counting sort), one more at the end.
    starts: Vec<u32>,
    /// Each cell's next free entry while filling.
    next: Vec<u32>,
    /// Dog indices by cell, ascending within a cell.
    dogs: Vec<u32>,
    /// Each dog's cell.
    cells: Vec<u32>,
}

impl NeighbourGrid {
    /// Room for `dogs` dogs. May allocate.
    pub(super) fn resize(&mut self, dogs: usize) {
        self.dogs.resize(dogs, 0);
        self.cells.resize(dogs, 0);
    }

    fn cell_of(&self, p: Vec2) -> (usize, usize) {
        let c = |v: f32| (((v + self.half_m) / CELL_M).floor().max(0.0) as usize).min(self.side - 1);
        (c(p.x), c(p.y))
    }

    /// Sorts `states` into the grid over `world`. Allocates only when the
    /// world grows.
    pub(super) fn build(&mut self, states: &[DogState], world: &WorldBound) {
        self.half_m = world.half_extent_m;
        self.side = ((2.0 * self.half_m / CELL_M).ceil() as usize).max(1);
        self.starts.clear();
        self.starts.resize(self.side * self.side + 1, 0);
        self.cells.resize(states.len(), 0);
        self.dogs.resize(states.len(), 0);
        for (i, s) in states.iter().enumerate() {
            let (cx, cz) = self.cell_of(s.position);
            let cell = cz * self.side + cx;
            self.cells[i] = cell as u32;
            self.starts[cell + 1] += 1;
        }
        for c in 0..self.side * self.side {
            self.starts[c + 1] += self.starts[c];
        }
        // Placed in index order, so each cell's dogs are ascending.
        self.next.clear();
        self.next.extend_from_slice(&self.starts);
        for (i, &cell) in self.cells.iter().enumerate() {
            let slot = &mut self.next[cell as usize];
            self.dogs[*slot as usize] = i as u32;
            *slot += 1;
        }
    }

    /// The dogs of `states` (as built) in the 3 × 3 cells around `p`, the
    /// dog at `p` among them: cell by cell, each in index order, so the
    /// same crowd gives the same order.
    pub(super) fn around<'a>(&'a self, p: Vec2, states: &'a [DogState]) -> impl Iterator<Item = &'a DogState> + 'a {
        let (cx, cz) = self.cell_of(p);
        let xs = cx.saturating_sub(1)..=(cx + 1).min(self.side - 1);
        (cz.saturating_sub(1)..=(cz + 1).min(self.side - 1)).flat_map(move |z| {
            let row = z * self.side;
            let (lo, hi) = (self.starts[row + xs.start()] as usize, self.starts[row + xs.end() + 1] as usize);
            // A row's cells are adjacent in `dogs`.
            self.dogs[lo..hi].iter().map(move |&i| &states[i as usize])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_dog_within_reach_is_a_candidate() {
        let world = WorldBound { half_extent_m: 20.0 };
        // A deterministic scatter, some outside the world and some coincident.
        let mut x = 0x9E37_79B9u32;
        let mut unit = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x as f32 / u32::MAX as f32
        };
        let mut states: Vec<DogState> = (0..400)
            .map(|_| DogState {
                position: Vec2::new(unit() * 46.0 - 23.0, unit() * 46.0 - 23.0),
                heading: Vec2::Y,
                speed_mps: 0.0,
            })
            .collect();
        states[7].position = states[3].position;
        let mut grid = NeighbourGrid::default();
        grid.resize(states.len());
        grid.build(&states, &world);
        let index = |s: &DogState| (s as *const DogState as usize - states.as_ptr() as usize) / size_of::<DogState>();
        let mut total = 0;
        for (i, me) in states.iter().enumerate() {
            let mut near: Vec<usize> = grid.around(me.position, &states).map(index).collect();
            let count = near.len();
            near.sort_unstable();
            near.dedup();
            assert_eq!(near.len(), count, "dog {i}: a candidate twice");
            for (j, s) in states.iter().enumerate() {
                if s.position.distance(me.position) <= STEERING_REACH_M {
                    assert!(near.binary_search(&j).is_ok(), "dog {i}: dog {j} within reach, not a candidate");
                }
            }
            total += count;
        }
        // And far fewer than all of them.
        assert!(total < states.len() * states.len() / 4, "{total}");
    }
}
