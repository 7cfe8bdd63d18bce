//! Base seeds: environment i of a batch or a pool is seeded `seed + i`, evaluation episode k
//! of object j `seed + 1000 j + k`. The sum must not pass `u64::MAX`: wrapped, the last
//! environments would repeat the first ones of seed 0 (base seed `2^64 - 1` made environment
//! 1 equal to environment 0 of seed 0). The seeds themselves are derived as they always
//! were; only a base seed that would wrap is refused.

use super::error::TaskError;

/// Refuses a base `seed` whose derived seeds `seed + 0 ..= seed + last_offset` would pass
/// `u64::MAX`, naming the seed, the allowed range and `why` (how the seeds are derived, for
/// the message).
pub fn check_seed_span(seed: u64, last_offset: u64, why: &str) -> Result<(), TaskError> {
    let largest = u64::MAX - last_offset;
    if seed <= largest {
        Ok(())
    } else {
        Err(TaskError::invalid(
            "seed",
            seed,
            format!("0..={largest} ({why} must not pass 2^64 - 1)"),
        ))
    }
}

/// [`check_seed_span`] for `num_envs` environments seeded `seed + i`.
pub fn check_environment_seed(seed: u64, num_envs: usize) -> Result<(), TaskError> {
    let environments = num_envs.max(1);
    check_seed_span(
        seed,
        (environments - 1) as u64,
        &format!("environment i is seeded seed + i, and {environments} environments"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_seed_leaves_room_for_every_environment() {
        assert!(check_environment_seed(u64::MAX, 1).is_ok());
        assert!(check_environment_seed(u64::MAX - 1, 2).is_ok());
        assert!(check_environment_seed(0, usize::MAX).is_ok());
        let e = check_environment_seed(u64::MAX, 2).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "invalid task parameter: seed = {}; allowed: 0..={} (environment i is seeded \
                 seed + i, and 2 environments must not pass 2^64 - 1)",
                u64::MAX,
                u64::MAX - 1
            )
        );
    }
}
