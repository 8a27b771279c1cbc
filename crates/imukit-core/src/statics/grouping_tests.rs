//! The grouping rule at its edges: two consecutive rests share a group when the
//! time from the last static sample of one to the first of the next is below
//! `min_gap` and their mean accelerations are within `merge_angle`.

use ndarray::Array1;

use super::tests::session;
use super::*;

#[test]
fn the_gap_is_measured_between_the_last_and_first_static_samples() {
    // The session's bump splits its second rest in two parts in one pose.
    let (t, a, g) = session();
    let dt = 0.01;
    let valid = Array1::from_elem(t.len(), true);
    let base = StaticOptions {
        min_rest: 0.5,
        ..Default::default()
    };
    let r = static_intervals(t.view(), a.view(), Some(g.view()), valid.view(), &base).unwrap();
    assert_eq!(r.groups, vec![0, 1, 1, 2]);
    let (prev, next) = (r.intervals[1], r.intervals[2]);
    let gap = t[next.0] - t[prev.1 - 1];
    // Half a sample either side of the gap decides the merge; the intervals do not
    // depend on min_gap.
    for (min_gap, joined) in [(gap + 0.5 * dt, true), (gap - 0.5 * dt, false)] {
        let opts = StaticOptions {
            min_gap,
            ..base.clone()
        };
        let r2 = static_intervals(t.view(), a.view(), Some(g.view()), valid.view(), &opts).unwrap();
        assert_eq!(r2.intervals, r.intervals);
        let expect = if joined {
            vec![0, 1, 1, 2]
        } else {
            vec![0, 1, 2, 3]
        };
        assert_eq!(r2.groups, expect, "gap {gap}, min_gap {min_gap}");
    }
}

#[test]
fn the_angle_between_parts_decides_the_merge() {
    // The two parts of the bumped rest are in one pose; the poses of the other
    // rests are 1.5 rad and 1 rad away. Measured angle of the bumped parts: the
    // accelerometer noise (0.01 m/s^2 per axis over >= 50 samples) and the 0.001 s
    // drift of x move the mean direction by well under 1e-3 rad.
    let (t, a, g) = session();
    let valid = Array1::from_elem(t.len(), true);
    for (merge_angle, expect) in [
        (1e-3, vec![0, 1, 1, 2]),
        (0.9, vec![0, 1, 1, 2]),
        (1.2, vec![0, 1, 1, 1]),
        (1.6, vec![0, 0, 0, 0]),
    ] {
        let opts = StaticOptions {
            min_rest: 0.5,
            min_gap: 10.0,
            merge_angle,
            ..Default::default()
        };
        let r = static_intervals(t.view(), a.view(), Some(g.view()), valid.view(), &opts).unwrap();
        assert_eq!(r.groups, expect, "merge_angle {merge_angle}");
    }
}
