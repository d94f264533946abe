//! Property tests over seeds and spec ranges (pure: no netconvert, no SUMO). Every sample
//! must give a consistent blueprint or an error naming the parameter — never a panic.

use std::collections::HashSet;

use proptest::prelude::*;

use crate::GenError;
use crate::demand::routes_xml;
use crate::families::{self, Family};
use crate::sample::Sampler;
use crate::spec::{GeometryRanges, Range, Spec};

fn range() -> impl Strategy<Value = Option<Range>> {
    prop_oneof![
        3 => Just(None),
        1 => (-50.0f64..1200.0).prop_map(|v| Some(Range::Fixed(v))),
        2 => (-50.0f64..1200.0, -50.0f64..1200.0).prop_map(|(a, b)| Some(Range::Span([a, b]))),
        1 => (0.0f64..10.0).prop_map(|a| Some(Range::Span([a, a + 2.0]))),
    ]
}

fn geometry(family: Family) -> impl Strategy<Value = GeometryRanges> {
    (range(), range(), range(), range(), range()).prop_map(move |(a, b, c, d, e)| {
        let mut g = GeometryRanges::default();
        match family {
            Family::Roundabout => {
                g.legs = a;
                g.radius_per_leg = b;
                g.ring_lanes = c;
                g.angle_jitter = d;
            }
            Family::TIntersection | Family::Cross => {
                g.road_angle = a;
                g.major_lanes = b;
                g.minor_lanes = c;
                g.major_speed = d;
            }
            Family::Merge => {
                g.main_lanes = a;
                g.ramp_angle = b;
                g.ramp_length = c;
                g.accel_length = d;
            }
        }
        g.leg_length = e;
        g
    })
}

fn check_blueprint(spec: &Spec, seed: u64) -> Result<(), GenError> {
    for &regulation in &spec.regulations {
        let mut sampler = Sampler::new(seed);
        let bp = families::build(spec, regulation, &mut sampler)?;
        let nodes: HashSet<&str> = bp.plain.nodes.iter().map(|n| n.id.as_str()).collect();
        let edges: HashSet<&str> = bp.plain.edges.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(nodes.len(), bp.plain.nodes.len(), "node ids unique");
        for e in &bp.plain.edges {
            assert!(
                nodes.contains(e.from.as_str()) && nodes.contains(e.to.as_str()),
                "{e:?}"
            );
            assert!(e.speed > 0.0 && e.lanes >= 1);
            assert!(e.shape.iter().flatten().all(|c| c.is_finite()));
        }
        for n in &bp.plain.nodes {
            assert!(n.x.is_finite() && n.y.is_finite());
        }
        for a in &bp.approaches {
            assert!(a.rate_vph.is_finite() && a.rate_vph >= 0.0);
            let total: f64 = a.routes.iter().map(|(_, s)| s).sum();
            assert!(
                (total - 1.0).abs() < 1e-9,
                "shares of {} sum to {total}",
                a.name
            );
            for (route, _) in &a.routes {
                assert!(
                    route.iter().all(|e| edges.contains(e.as_str())),
                    "{route:?}"
                );
            }
        }
        let total: f64 = bp.approaches.iter().map(|a| a.rate_vph).sum();
        assert!(
            total <= bp.capacity_vph + 1e-6,
            "demand {total} above capacity {}",
            bp.capacity_vph
        );
        routes_xml(&bp.approaches, &spec.drivers, 120.0, &mut sampler)?;
    }
    Ok(())
}

fn family() -> impl Strategy<Value = Family> {
    prop_oneof![
        Just(Family::Roundabout),
        Just(Family::TIntersection),
        Just(Family::Cross),
        Just(Family::Merge)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn every_sample_is_consistent_or_names_its_parameter(
        (family, geometry) in family().prop_flat_map(|f| (Just(f), geometry(f))),
        demand in range(),
        seed in any::<u64>(),
    ) {
        let Ok(mut spec) = Spec::for_family(family, vec![], seed, 1) else {
            return Err(TestCaseError::fail("default spec must be valid"));
        };
        spec.geometry = geometry;
        spec.demand.major_rate = demand;
        match check_blueprint(&spec, seed) {
            Ok(()) => {}
            Err(GenError::Parameter { parameter, message }) => {
                prop_assert!(
                    ["geometry.", "demand.", "drivers."].iter().any(|p| parameter.starts_with(p)),
                    "unexpected parameter name {parameter}: {message}"
                );
                prop_assert!(!message.is_empty());
            }
            Err(other) => prop_assert!(false, "unexpected error kind: {other}"),
        }
    }

    #[test]
    fn default_ranges_always_sample(family in family(), seed in any::<u64>()) {
        let spec = Spec::for_family(family, vec![], seed, 1).map_err(|e| TestCaseError::fail(e.to_string()))?;
        check_blueprint(&spec, seed).map_err(|e| TestCaseError::fail(e.to_string()))?;
    }
}
