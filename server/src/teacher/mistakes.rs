//! The teacher's mistakes: a command heard as another action, a qualifier
//! heard (or said) as its opposite.

use rand::Rng;

use crate::learn::{Action, Qualifier, N_ACTIONS};

/// One of the three actions other than `action`, uniformly: what a
/// misrecognised command turns into.
pub fn other_action(action: Action, rng: &mut impl Rng) -> Action {
    // Draw among the other N - 1 columns and skip over the intended one.
    let drawn_idx = rng.random_range(0..N_ACTIONS - 1);
    let other_idx = if drawn_idx >= action.index() {
        drawn_idx + 1
    } else {
        drawn_idx
    };
    Action::from_index(other_idx).unwrap_or(action)
}

/// The opposite judgement: good and bad swap, excellent and terrible swap.
/// "Goal" has no opposite and stays as it is.
pub fn flipped_qualifier(qualifier: Qualifier) -> Qualifier {
    match qualifier {
        Qualifier::Good => Qualifier::Bad,
        Qualifier::Bad => Qualifier::Good,
        Qualifier::Excellent => Qualifier::Terrible,
        Qualifier::Terrible => Qualifier::Excellent,
        Qualifier::Goal => Qualifier::Goal,
    }
}

/// `intended`, or with probability `wrong_rate` a random other action.
pub fn heard_command(intended: Action, wrong_rate: f64, rng: &mut impl Rng) -> Action {
    if rng.random::<f64>() < wrong_rate {
        other_action(intended, rng)
    } else {
        intended
    }
}

/// `intended`, or with probability `wrong_rate` its opposite.
pub fn heard_qualifier(intended: Qualifier, wrong_rate: f64, rng: &mut impl Rng) -> Qualifier {
    if rng.random::<f64>() < wrong_rate {
        flipped_qualifier(intended)
    } else {
        intended
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn other_action_is_never_the_intended_one_and_covers_the_rest() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut seen = [0u32; 4];
        for _ in 0..300 {
            let action = other_action(Action::Left, &mut rng);
            assert_ne!(action, Action::Left);
            seen[action.index()] += 1;
        }
        assert_eq!(seen[Action::Left.index()], 0);
        assert!(seen
            .iter()
            .enumerate()
            .all(|(idx, &n)| idx == Action::Left.index() || n > 50));
    }

    #[test]
    fn flipping_swaps_opposites_and_keeps_goal() {
        for qualifier in Qualifier::ALL {
            assert_eq!(flipped_qualifier(flipped_qualifier(qualifier)), qualifier);
        }
        assert_eq!(flipped_qualifier(Qualifier::Good), Qualifier::Bad);
        assert_eq!(flipped_qualifier(Qualifier::Terrible), Qualifier::Excellent);
        assert_eq!(flipped_qualifier(Qualifier::Goal), Qualifier::Goal);
    }

    #[test]
    fn rates_of_zero_and_one_are_never_and_always() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..100 {
            assert_eq!(
                heard_command(Action::Forward, 0.0, &mut rng),
                Action::Forward
            );
            assert_ne!(
                heard_command(Action::Forward, 1.0, &mut rng),
                Action::Forward
            );
            assert_eq!(
                heard_qualifier(Qualifier::Good, 1.0, &mut rng),
                Qualifier::Bad
            );
        }
    }
}
