//! Flights of the backup manoeuvres, as positions: what the airspace-wide verification compares
//! between vehicles.
//!
//! A vehicle's *committed flight* is the flight of the manoeuvre that saves its current state
//! (known to its shield): what it flies if every input it is offered from now on is refused. Its
//! positions are one per control period from the state it starts at; once the manoeuvre is at
//! rest the vehicle stays within the rest drift bound ([`super::Verifier::tail`]) of its last
//! position for good (the assumption the single-vehicle claim rests on): a vehicle that stays at
//! rest keeps that ball (a ball recomputed about each later state would not nest in it). Two flights *meet* when,
//! at some control period, their vehicles' centres come closer than the sum of their radii plus
//! their drift bounds there. The airspace-wide argument is in `docs/shield.md`.

/// A ball (m, world frame N) a vehicle at rest stays in for good: its centre and radius.
pub type RestBall = ([f64; 3], f64);

/// A flight's positions (m, world frame N), one per control period from its start, and the ball
/// its vehicle stays in from its last position on: about the last position with the rest drift
/// bound when the flight came to rest there (or, for a vehicle already at rest, the ball its
/// committed flight came to rest in earlier); `None` when it did not come to rest (a state no
/// manoeuvre saves: nothing is known after its end, and nothing is checked there).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Flight {
    /// Positions, one per control period, the start's first.
    pub positions: Vec<[f64; 3]>,
    /// The ball the vehicle stays in from the last position on, if the flight came to rest.
    pub rest: Option<RestBall>,
}

impl Flight {
    /// An empty flight (no vehicle: it meets nothing).
    pub fn new() -> Flight {
        Flight::default()
    }

    /// Clears the flight for a new recording.
    #[inline]
    pub fn clear(&mut self) {
        self.positions.clear();
        self.rest = None;
    }

    /// A vehicle at `position` already at rest in `ball`.
    pub fn resting(&mut self, position: [f64; 3], ball: RestBall) {
        self.positions.clear();
        self.positions.push(position);
        self.rest = Some(ball);
    }

    /// Where the vehicle is `k` control periods after the flight's start, and how far from that
    /// point it may be: the recorded position (0), or from the last position on the rest ball;
    /// `None` from the last position on of a flight that did not come to rest, or of an empty
    /// one.
    #[inline]
    pub fn at(&self, k: usize) -> Option<(&[f64; 3], f64)> {
        let last = self.positions.len().checked_sub(1)?;
        if k < last {
            Some((&self.positions[k], 0.0))
        } else {
            match &self.rest {
                Some((c, e)) => Some((c, *e)),
                None if k == last => Some((&self.positions[k], 0.0)),
                None => None,
            }
        }
    }

    /// Whether the whole flight, its rest ball included, lies in `ball` (a flight that did not
    /// come to rest does not).
    pub fn inside(&self, ball: &RestBall) -> bool {
        let (c, r) = ball;
        match &self.rest {
            Some((rc, re)) => {
                dist2(rc, c).sqrt() + re <= *r
                    && self.positions.iter().all(|p| dist2(p, c) <= r * r)
            }
            None => false,
        }
    }

    /// The farthest (m) the vehicle gets from `from` over the flight, its rest ball included
    /// (0 for an empty flight).
    pub fn reach(&self, from: &[f64; 3]) -> f64 {
        let d = self
            .positions
            .iter()
            .map(|p| dist2(p, from))
            .fold(0.0f64, f64::max)
            .sqrt();
        match &self.rest {
            Some((c, e)) => d.max(dist2(c, from).sqrt() + e),
            None => d,
        }
    }
}

#[inline]
fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    x * x + y * y + z * z
}

/// The first control period, counted from now, at which flights `a` and `b` meet: `a` from its
/// entry `a_from` on and `b` from `b_from` on at the same times, their vehicles' centres closer
/// than `gap` (m: the sum of their radii) plus both drift bounds there. `None` when they never
/// do: after both ends (or once a flight that did not come to rest has ended) nothing changes,
/// so the check ends there.
pub fn first_meeting(
    a: &Flight,
    a_from: usize,
    b: &Flight,
    b_from: usize,
    gap: f64,
) -> Option<usize> {
    let (la, lb) = (a.positions.len(), b.positions.len());
    // Past both ends the positions hold: one comparison there covers the rest of time.
    let span = la
        .saturating_sub(a_from)
        .max(lb.saturating_sub(b_from))
        .max(1);
    for k in 0..span {
        let (Some((pa, ea)), Some((pb, eb))) = (a.at(a_from + k), b.at(b_from + k)) else {
            return None;
        };
        let r = gap + ea + eb;
        if dist2(pa, pb) < r * r {
            return Some(k);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(from: [f64; 3], step: [f64; 3], n: usize, rest: Option<f64>) -> Flight {
        let positions: Vec<[f64; 3]> = (0..n)
            .map(|k| std::array::from_fn(|c| from[c] + step[c] * k as f64))
            .collect();
        let rest = rest.map(|e| (positions[n - 1], e));
        Flight { positions, rest }
    }

    /// Head-on flights meet where they cross; offset by their time shift they are compared at
    /// the same instants; after their ends, rest balls count.
    #[test]
    fn flights_meet_at_the_same_instants() {
        let a = line([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], 11, Some(0.0));
        let b = line([2.0, 0.0, 0.0], [-0.1, 0.0, 0.0], 11, Some(0.0));
        // At k they are 2 − 0.2k apart: closer than 0.25 from k = 9.
        assert_eq!(first_meeting(&a, 0, &b, 0, 0.25), Some(9));
        // Shifted by one period (1.9 − 0.2k apart), the first meeting is at k = 9 too.
        assert_eq!(first_meeting(&a, 0, &b, 1, 0.25), Some(9));
        assert_eq!(first_meeting(&a, 1, &b, 0, 0.25), Some(9));
        assert_eq!(first_meeting(&a, 0, &b, 0, 0.1), Some(10));
        // Both end 1 m apart at rest: drift bounds of 0.4 each reach across a 0.3 gap.
        let (c, d) = (
            line([0.0; 3], [0.0; 3], 3, Some(0.4)),
            line([1.0, 0.0, 0.0], [0.0; 3], 5, Some(0.4)),
        );
        // (d rests from entry 4 on: its drift bound counts from there.)
        assert_eq!(first_meeting(&c, 0, &d, 0, 0.3), Some(4));
        assert_eq!(first_meeting(&c, 0, &d, 0, 0.1), None);
        // A flight that did not come to rest is not checked past its end.
        let e = line([1.0, 0.0, 0.0], [0.0; 3], 2, None);
        assert_eq!(first_meeting(&c, 0, &e, 0, 0.3), None);
        assert_eq!(first_meeting(&c, 0, &Flight::new(), 0, 10.0), None);
        assert!((d.reach(&[0.0; 3]) - 1.4).abs() < 1e-12);
        // A vehicle at rest in a ball from before: the ball, not its position, from entry 0 on.
        let mut f = Flight::new();
        f.resting([0.5, 0.0, 0.0], ([0.0; 3], 0.1));
        assert_eq!(first_meeting(&f, 0, &d, 0, 0.45), None);
        assert_eq!(first_meeting(&f, 0, &d, 0, 0.95), Some(0));
        assert!((f.reach(&[0.5, 0.0, 0.0]) - 0.6).abs() < 1e-12);
        assert!(c.inside(&([0.0; 3], 0.4)) && !c.inside(&([0.0; 3], 0.39)));
        assert!(!d.inside(&([1.0, 0.0, 0.0], 10.0)) || d.inside(&([0.0; 3], 10.0)));
        assert!(!e.inside(&([1.0, 0.0, 0.0], 10.0)), "not at rest");
    }
}
