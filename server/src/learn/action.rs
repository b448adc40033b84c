//! The four discrete actions and the velocity each one means.

use crate::sim::Velocity;

/// A basic discrete action. Each state keeps one Q-value per action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Action {
    /// Drive straight ahead.
    Forward,
    /// Drive straight back.
    Backward,
    /// Turn on the spot to the left.
    Left,
    /// Turn on the spot to the right.
    Right,
}

/// Number of discrete actions, the width of a Q-table row.
pub const N_ACTIONS: usize = 4;

impl Action {
    /// Every action, in Q-table column order.
    pub const ALL: [Action; N_ACTIONS] = [
        Action::Forward,
        Action::Backward,
        Action::Left,
        Action::Right,
    ];

    /// Column of this action in a Q-table row.
    pub fn index(self) -> usize {
        match self {
            Action::Forward => 0,
            Action::Backward => 1,
            Action::Left => 2,
            Action::Right => 3,
        }
    }

    /// The action in column `index`, if any.
    pub fn from_index(index: usize) -> Option<Action> {
        Action::ALL.get(index).copied()
    }

    /// The action that undoes this one (forward/backward, left/right).
    pub fn opposite(self) -> Action {
        match self {
            Action::Forward => Action::Backward,
            Action::Backward => Action::Forward,
            Action::Left => Action::Right,
            Action::Right => Action::Left,
        }
    }

    /// Lower-case English name, as used in logs and on the wire.
    pub fn name(self) -> &'static str {
        match self {
            Action::Forward => "forward",
            Action::Backward => "backward",
            Action::Left => "left",
            Action::Right => "right",
        }
    }

    /// Parses a lower-case English name.
    pub fn from_name(name: &str) -> Option<Action> {
        Action::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// The velocity of each discrete action: the paper's "va", the value of an
/// action in the task's domain. Blends of two actions mix these linearly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionVelocities {
    /// Speed of `Forward`, m/s.
    pub forward_m_s: f32,
    /// Speed of `Backward` (a positive number; it drives backward), m/s.
    pub backward_m_s: f32,
    /// Turn rate of `Left` and `Right`, rad/s.
    pub turn_rad_s: f32,
}

impl Default for ActionVelocities {
    fn default() -> Self {
        ActionVelocities {
            forward_m_s: 0.5,
            backward_m_s: 0.25,
            turn_rad_s: 60f32.to_radians(),
        }
    }
}

impl ActionVelocities {
    /// The velocity of one discrete action.
    pub fn of(&self, action: Action) -> Velocity {
        match action {
            Action::Forward => Velocity {
                linear_m_s: self.forward_m_s,
                angular_rad_s: 0.0,
            },
            Action::Backward => Velocity {
                linear_m_s: -self.backward_m_s,
                angular_rad_s: 0.0,
            },
            Action::Left => Velocity {
                linear_m_s: 0.0,
                angular_rad_s: self.turn_rad_s,
            },
            Action::Right => Velocity {
                linear_m_s: 0.0,
                angular_rad_s: -self.turn_rad_s,
            },
        }
    }
}
