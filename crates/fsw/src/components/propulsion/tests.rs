use super::*;
use crate::base::hw::THRUSTER_COUNT;

fn propulsion() -> Propulsion {
    let g = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    Propulsion::new(g, &Params::new()).unwrap()
}

/// With no demand the valves stay shut and no gas is counted; a demand opens them, the planned
/// mean wrench is the valve model's flow over the cycle, and the gas is the valve-slots flowing.
#[test]
fn a_demand_opens_the_valves_and_the_gas_is_what_flows() {
    let mut p = propulsion();
    assert_eq!(p.plan(0, None), Wrench::ZERO);
    for t in 0..SLOTS as u64 {
        assert_eq!(p.valve_bits(t, true), 0);
    }
    assert_eq!(p.gas_used(), 0.0);
    let demand = Wrench::new(0.6, 0.0, 0.0);
    let mut model = p.valves;
    let mut tick = SLOTS as u64;
    let (mut flowed, mut sum) = (0u32, Wrench::ZERO);
    for c in 0..500 {
        let planned = p.plan(tick, Some(demand));
        let predicted = model.predict(p.schedule()).mean_wrench(&p.table);
        assert_eq!(planned, predicted);
        if c >= 100 {
            sum += planned;
        }
        for t in tick..tick + SLOTS as u64 {
            let bits = p.valve_bits(t, true);
            assert_eq!(bits, p.schedule().slot((t - tick) as usize));
            flowed += model.step(bits).count_ones();
        }
        tick += SLOTS as u64;
    }
    assert!(flowed > 0);
    assert_eq!(p.gas_used(), f64::from(flowed) / f64::from(ROBOT_BASE_HZ));
    // Its housekeeping points: the bits last written and the gas used.
    let mut tlm = Telemetry::new();
    let last = p.valve_bits(tick - 1, true);
    p.housekeeping(&mut tlm);
    assert_eq!(tlm.get(Point::Valves), f64::from(last));
    assert!(tlm.get(Point::GasUsed) > 0.0);
    assert_eq!(tlm.get(Point::GasUsed), p.gas_used() as f32 as f64);
    // Past the start, the mean of the planned wrenches follows the demand.
    let mean = sum * (1.0 / 400.0);
    assert!((mean.fx - demand.fx).abs() < 0.01, "{mean:?}");
}

/// Thrust not allowed (a mode without thrust, a stale frame) and slots past the cycle's last
/// read shut, whatever the schedule holds.
#[test]
fn valves_read_shut_when_not_allowed_or_past_the_cycle() {
    let mut p = propulsion();
    p.plan(100, Some(Wrench::new(3.0, 3.0, 0.5)));
    assert!(p.schedule().slot(0) != 0);
    assert_eq!(p.valve_bits(100, false), 0);
    assert_eq!(p.valve_bits(100 + SLOTS as u64, true), 0);
    assert_eq!(p.valve_bits(u64::MAX, true), 0);
    assert_ne!(p.valve_bits(101, true), 0);
}

/// A derated jet changes the table the allocation counts on; clearing faults restores the
/// rated layout; a derating of no jet or to no thrust is not taken.
#[test]
fn derating_and_restoring_the_layout() {
    let params = Params::new();
    let mut p = propulsion();
    let rated = p.table().wrench(1);
    p.derate(0, 0.5, &params);
    assert_eq!(p.table().wrench(1), rated * 0.5);
    assert_eq!(p.geometry.thrusters()[0].thrust, 0.5);
    p.restore(&params);
    assert_eq!(p.table().wrench(1), rated);
    // A jet that is not there, or no thrust left: not taken.
    p.derate(THRUSTER_COUNT, 0.5, &params);
    p.derate(2, 0.0, &params);
    assert_eq!(p.geometry, p.rated);
    assert_eq!(
        p.table().wrench(0xFF),
        PatternTable::new(&p.rated, weights(&params)).wrench(0xFF)
    );
}

/// A parameter change rebuilds only what it feeds: the weights the table, the timing the
/// modulator and the valve model; a timing the modulator cannot honour is not taken.
#[test]
fn parameters_rebuild_what_they_feed() {
    let mut params = Params::new();
    let mut p = propulsion();
    params.set(ParamId::AllocGasWeight, 3.0).unwrap();
    p.param_changed(ParamId::AllocGasWeight, &params);
    assert_eq!(p.table().weights().gas, 3.0);
    let min_on = p.modulator().min_on();
    params.set(ParamId::ValveMinOn, 0.004).unwrap();
    p.param_changed(ParamId::ValveMinOn, &params);
    assert_ne!(p.modulator().min_on(), min_on);
    assert_eq!(*p.valves().timing(), valve_timing(&params));
    // Another parameter touches nothing.
    let table = p.table().weights().gas;
    params.set(ParamId::AllocGasWeight, 5.0).unwrap();
    p.param_changed(ParamId::TorqueLimit, &params);
    assert_eq!(p.table().weights().gas, table);
}
