//! The 4 x 4 grid world with height levels of thesis section 3.2.

use super::{FiniteMdp, MdpError};

/// The five actions; moves change the position `[x y]` by the given offset (`y` grows
/// downwards: the start `[0 3]` is the left-bottom corner).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// `y - 1`.
    Up,
    /// `x - 1`.
    Left,
    /// `y + 1`.
    Down,
    /// `x + 1`.
    Right,
    /// No move.
    Stay,
}

impl Action {
    /// All actions in index order.
    pub const ALL: [Action; 5] = [
        Action::Up,
        Action::Left,
        Action::Down,
        Action::Right,
        Action::Stay,
    ];

    /// The intended displacement `[dx dy]`.
    pub fn offset(self) -> [i32; 2] {
        match self {
            Action::Up => [0, -1],
            Action::Left => [-1, 0],
            Action::Down => [0, 1],
            Action::Right => [1, 0],
            Action::Stay => [0, 0],
        }
    }

    /// The action norm `||a1 - a2||_a` of section 3.2.6 used here: the L1 distance of the
    /// intended displacements (opposite moves 2, perpendicular moves 2, a move and staying 1).
    pub fn distance(a1: usize, a2: usize) -> f64 {
        let (o1, o2) = (Self::ALL[a1].offset(), Self::ALL[a2].offset());
        f64::from((o1[0] - o2[0]).abs() + (o1[1] - o2[1]).abs())
    }
}

/// A 4 x 4 grid world: state `s` in `0..16` at position `p(s) = [s / 4, s mod 4] = [x y]`,
/// height `h(x, y)` in `0..=3`. A move to a neighbour is possible if it stays on the grid
/// and the height changes by at most one level; an impossible move leaves the agent where
/// it is (the thesis calls these actions invalid; keeping them as "stay" gives every state
/// the same five actions, as (3.7) needs). Transitions are deterministic. The reward for
/// goal `c = [g_x g_y]` is `r(s, c) = (36 - 10 |h(s) - h(c)| - ||p(s) - c||_1) / 36` for
/// every action.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GridWorld {
    /// `heights[y][x]`, rows from the top (`y = 0`) to the bottom (`y = 3`).
    pub heights: [[u8; 4]; 4],
}

impl GridWorld {
    /// The side length.
    pub const SIZE: usize = 4;
    /// The number of states.
    pub const N_STATES: usize = 16;

    /// The grid world of figs. 3.5 and 3.8, with the hill chosen here (the thesis only
    /// draws it): its top `[2 2]` (height 3) can only be climbed from `[2 1]` (height 2),
    /// so reaching the goal `[2 2]` takes a detour over the top row while the goals `[2 1]`
    /// and `[2 3]` are reached directly (rows from the top, `x` from the left):
    ///
    /// ```text
    /// y=0: 0 0 1 0
    /// y=1: 0 1 2 1
    /// y=2: 0 1 3 1
    /// y=3: 0 0 1 0
    /// ```
    pub fn hill() -> Self {
        Self {
            heights: [[0, 0, 1, 0], [0, 1, 2, 1], [0, 1, 3, 1], [0, 0, 1, 0]],
        }
    }

    /// The flat world of figs. 3.6 and 3.7 (`h = 0` everywhere).
    pub fn flat() -> Self {
        Self {
            heights: [[0; 4]; 4],
        }
    }

    /// `s = 4 x + y`.
    pub fn state(x: usize, y: usize) -> usize {
        4 * x + y
    }

    /// `p(s) = [s / 4, s mod 4]`.
    pub fn position(s: usize) -> [usize; 2] {
        [s / 4, s % 4]
    }

    /// `h(p(s))`.
    pub fn height(&self, s: usize) -> u8 {
        let [x, y] = Self::position(s);
        self.heights[y][x]
    }

    /// The successor of `s` under `action`.
    pub fn successor(&self, s: usize, action: Action) -> usize {
        let [x, y] = Self::position(s);
        let [dx, dy] = action.offset();
        let (nx, ny) = (x as i32 + dx, y as i32 + dy);
        if !(0..4).contains(&nx) || !(0..4).contains(&ny) {
            return s;
        }
        let t = Self::state(nx as usize, ny as usize);
        if (i32::from(self.height(t)) - i32::from(self.height(s))).abs() > 1 {
            return s;
        }
        t
    }

    /// The reward of section 3.2 for goal `[g_x g_y]`.
    pub fn reward(&self, s: usize, goal: [usize; 2]) -> f64 {
        let [x, y] = Self::position(s);
        let hg = self.heights[goal[1]][goal[0]];
        let dh = (i32::from(self.height(s)) - i32::from(hg)).abs();
        let l1 = x.abs_diff(goal[0]) + y.abs_diff(goal[1]);
        (36.0 - 10.0 * f64::from(dh) - l1 as f64) / 36.0
    }

    /// The MDP of goal (context) `c = [g_x g_y]`.
    pub fn mdp(&self, goal: [usize; 2]) -> Result<FiniteMdp, MdpError> {
        let transitions = (0..Self::N_STATES)
            .map(|s| {
                Action::ALL
                    .iter()
                    .map(|&a| vec![(self.successor(s, a), 1.0)])
                    .collect()
            })
            .collect();
        let rewards = (0..Self::N_STATES)
            .map(|s| vec![self.reward(s, goal); Action::ALL.len()])
            .collect();
        FiniteMdp::new(transitions, rewards)
    }

    /// The states visited by `policy` from `start` for `steps` steps.
    pub fn rollout(&self, policy: &[usize], start: usize, steps: usize) -> Vec<usize> {
        let mut path = vec![start];
        for _ in 0..steps {
            let s = *path.last().expect("non-empty");
            path.push(self.successor(s, Action::ALL[policy[s]]));
        }
        path
    }
}
