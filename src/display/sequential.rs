//! Time-multiplexed displays (Love et al. 2009): one plane per refresh, in a
//! fixed order, locked to the refresh count, so a missed refresh is repaired
//! by the next frame rather than swapping planes for good.

/// The plane shown at absolute refresh `refresh` of a sequence of `planes`.
pub fn plane_for_refresh(refresh: u64, planes: usize) -> usize {
    (refresh % planes.max(1) as u64) as usize
}

/// One line per frame for external hardware (a lens driver) to follow.
pub fn sync_line(frame: u64, refresh: u64, plane: usize, plane_name: &str) -> String {
    format!("frame {frame} refresh {refresh} plane {plane} {plane_name}")
}
