mod common;

use mann_core::{CrowdEvaluator, Kernel, Mann, MannConfig, MannParameters, ModelKind, Precision};

fn odd_config() -> MannConfig {
    // Sizes that are not multiples of the kernels' panels or chunks, and a
    // gating index set that is not the paper's.
    MannConfig {
        inputs: 37,
        outputs: 23,
        hidden: 19,
        experts: 3,
        gating_hidden: 7,
        gating_indices: vec![36, 0, 5, 11, 12],
        kind: ModelKind::Mann,
    }
}

fn assert_close(a: &[f32], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
        assert!((x as f64 - y).abs() <= tol * (1.0 + y.abs()), "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn evaluation_equals_blending_the_expert_weights() {
    for config in [odd_config(), MannConfig::paper_io(4, 64)] {
        let p = MannParameters::random(config.clone(), 3);
        let net = Mann::new(&p, Precision::F32).unwrap();
        let mut s = net.scratch();
        let x = common::inputs(&p, 5, 1);
        let (mut y, mut g) = (vec![0.0; config.outputs], vec![0.0; config.experts]);
        for row in x.chunks(config.inputs) {
            net.evaluate(row, &mut y, &mut g, &mut s).unwrap();
            let (ry, rg) = common::reference(&p, row);
            assert_close(&y, &ry, 1e-4, "output");
            assert_close(&g, &rg, 1e-5, "gating");
            assert!((g.iter().sum::<f32>() - 1.0).abs() < 1e-5, "gating weights sum to one");
        }
    }
}

#[test]
fn gating_reads_the_chosen_normalised_inputs_only() {
    let config = odd_config();
    let p = MannParameters::random(config.clone(), 11);
    let net = Mann::new(&p, Precision::F32).unwrap();
    let mut s = net.scratch();
    let mut x = common::inputs(&p, 1, 2);
    let (mut y, mut g0, mut g1) = (vec![0.0; config.outputs], vec![0.0; 3], vec![0.0; 3]);
    net.evaluate(&x, &mut y, &mut g0, &mut s).unwrap();
    x[1] += 10.0; // not a gating input
    net.evaluate(&x, &mut y, &mut g1, &mut s).unwrap();
    assert_eq!(g0, g1);
    x[36] += 1.0; // a gating input
    net.evaluate(&x, &mut y, &mut g1, &mut s).unwrap();
    assert_ne!(g0, g1);
}

#[test]
fn zero_standard_deviation_counts_as_one() {
    let mut p = MannParameters::random(odd_config(), 5);
    p.x_std[3] = 0.0;
    p.y_std[4] = 0.0;
    let net = Mann::new(&p, Precision::F32).unwrap();
    let mut s = net.scratch();
    let x = common::inputs(&p, 1, 9);
    let (mut y, mut g) = (vec![0.0; 23], vec![0.0; 3]);
    net.evaluate(&x, &mut y, &mut g, &mut s).unwrap();
    assert!(y.iter().all(|v| v.is_finite()));
    let (ry, _) = common::reference(&p, &x);
    assert_close(&y, &ry, 1e-4, "output with zero std");
}

#[test]
fn batch_and_crowd_equal_one_character_at_a_time() {
    let p = MannParameters::random(MannConfig::paper_io(4, 64), 8);
    let net = Mann::new(&p, Precision::F32).unwrap();
    let c = net.config().clone();
    let n = 13;
    let x = common::inputs(&p, n, 4);
    let (mut y1, mut g1) = (vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
    let mut s = net.scratch();
    for i in 0..n {
        net.evaluate(
            &x[i * c.inputs..(i + 1) * c.inputs],
            &mut y1[i * c.outputs..(i + 1) * c.outputs],
            &mut g1[i * c.experts..(i + 1) * c.experts],
            &mut s,
        )
        .unwrap();
    }
    let (mut yb, mut gb) = (vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
    let mut sb = net.batch_scratch(n);
    net.evaluate_batch(&x, &mut yb, &mut gb, &mut sb).unwrap();
    for threads in [1, 2, 3] {
        let mut crowd = CrowdEvaluator::new(&net, n, threads).unwrap();
        let (mut yc, mut gc) = (vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
        crowd.evaluate(&net, &x, &mut yc, &mut gc).unwrap();
        for (a, b) in yc.iter().zip(&y1) {
            assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "crowd of {threads}: {a} vs {b}");
        }
        assert_eq!(gc, g1);
    }
    for (a, b) in yb.iter().zip(&y1) {
        assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "batch: {a} vs {b}");
    }
    assert_eq!(gb, g1);
}

#[test]
fn half_precision_weights_stay_close_to_f32() {
    let p = MannParameters::random(MannConfig::paper_io(8, 128), 21);
    let (n32, n16) = (Mann::new(&p, Precision::F32).unwrap(), Mann::new(&p, Precision::F16).unwrap());
    assert_eq!(n16.expert_weight_bytes() * 2, n32.expert_weight_bytes());
    let (mut s32, mut s16) = (n32.scratch(), n16.scratch());
    let x = common::inputs(&p, 8, 3);
    let (mut y32, mut y16, mut g) = (vec![0.0; 363], vec![0.0; 363], vec![0.0; 8]);
    let mut worst = 0.0f32;
    for row in x.chunks(480) {
        n32.evaluate(row, &mut y32, &mut g, &mut s32).unwrap();
        n16.evaluate(row, &mut y16, &mut g, &mut s16).unwrap();
        for ((a, b), s) in y32.iter().zip(&y16).zip(&p.y_std) {
            worst = worst.max((a - b).abs() / s);
        }
    }
    // f16 keeps 11 bits of mantissa: errors of a few 1e-3 of an output's std.
    assert!(worst > 0.0, "f16 storage must actually round the weights");
    assert!(worst < 2e-2, "f16 error {worst} of an output std");
}

#[test]
fn wrong_buffer_sizes_are_errors_not_panics() {
    let p = MannParameters::random(odd_config(), 1);
    let net = Mann::new(&p, Precision::F32).unwrap();
    let mut s = net.scratch();
    let (mut y, mut g) = (vec![0.0; 23], vec![0.0; 3]);
    let e = net.evaluate(&[0.0; 36], &mut y, &mut g, &mut s).unwrap_err();
    assert_eq!((e.buffer, e.expected, e.found), ("input", 37, 36));
    assert!(net.evaluate(&[0.0; 37], &mut y[..22], &mut g, &mut s).is_err());
    assert!(net.evaluate(&[0.0; 37], &mut y, &mut g[..2], &mut s).is_err());
    // Two characters do not fit a one-character scratch.
    let (mut y2, mut g2) = (vec![0.0; 46], vec![0.0; 6]);
    assert!(net.evaluate_batch(&[0.0; 74], &mut y2, &mut g2, &mut s).is_err());
    // A scratch made for another model is refused.
    let other = Mann::new(&MannParameters::random(MannConfig::paper_io(2, 16), 1), Precision::F32).unwrap();
    assert!(net.evaluate(&[0.0; 37], &mut y, &mut g, &mut other.scratch()).is_err());
}

#[test]
fn invalid_parameters_are_rejected() {
    let mut p = MannParameters::random(odd_config(), 1);
    p.experts[1].weight[7] = f32::NAN;
    let e = Mann::new(&p, Precision::F32).unwrap_err().to_string();
    assert!(e.contains("experts.1.weight") && e.contains("element 7"), "{e}");
    let mut p = MannParameters::random(odd_config(), 1);
    p.gating[0].bias.pop();
    let e = Mann::new(&p, Precision::F32).unwrap_err().to_string();
    assert!(e.contains("gating.0.bias"), "{e}");
    let mut c = odd_config();
    c.gating_indices.push(37);
    assert!(Mann::new(&MannParameters::zeros(c), Precision::F32).is_err());
}

/// Every kernel this CPU has (all three on an AVX-512 machine) gives the
/// same network for the crowd sizes 1, 3, 17 and 128, in f32 and f16: equal
/// to one character at a time on the portable kernel up to the order of f32
/// additions, and to the float64 reference.
#[test]
fn every_kernel_evaluates_crowds_like_one_character_at_a_time() {
    let p = MannParameters::random(MannConfig::paper_io(4, 64), 17);
    let here: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.is_available()).collect();
    if mann_core::cpu::kernel_from_env() == Ok(None) {
        let cpu: Vec<Kernel> = mann_core::cpu::Features::detect().kernels().collect();
        assert_eq!(here, cpu, "every kernel this CPU has must be tested");
    }
    for precision in [Precision::F32, Precision::F16] {
        let mut net = Mann::new(&p, precision).unwrap();
        let c = net.config().clone();
        let n_max = 128;
        let x = common::inputs(&p, n_max, 6);
        // One character at a time, portable kernel: the baseline.
        net.set_kernel(Kernel::Portable).unwrap();
        let (mut y1, mut g1) = (vec![0.0; n_max * c.outputs], vec![0.0; n_max * c.experts]);
        let mut s = net.scratch();
        for i in 0..n_max {
            let (yi, gi) = (&mut y1[i * c.outputs..][..c.outputs], &mut g1[i * c.experts..][..c.experts]);
            net.evaluate(&x[i * c.inputs..][..c.inputs], yi, gi, &mut s).unwrap();
        }
        if precision == Precision::F32 {
            for i in (0..n_max).step_by(31) {
                let (ry, _) = common::reference(&p, &x[i * c.inputs..][..c.inputs]);
                assert_close(&y1[i * c.outputs..][..c.outputs], &ry, 1e-4, "portable output");
            }
        }
        for &kernel in &here {
            net.set_kernel(kernel).unwrap();
            assert_eq!(net.kernel(), kernel);
            for n in [1, 3, 17, 128] {
                let (mut y, mut g) = (vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
                net.evaluate_batch(&x[..n * c.inputs], &mut y, &mut g, &mut net.batch_scratch(n)).unwrap();
                let mut crowd = CrowdEvaluator::new(&net, n, 2).unwrap();
                let (mut yc, mut gc) = (vec![0.0; n * c.outputs], vec![0.0; n * c.experts]);
                crowd.evaluate(&net, &x[..n * c.inputs], &mut yc, &mut gc).unwrap();
                // Hidden layers of 64 and inputs of 480: f32 sums in another
                // order differ by a few units in the last place of their
                // terms' magnitude, far below 1e-5 of the outputs here.
                for (what, out, gate) in [("batch", &y, &g), ("crowd", &yc, &gc)] {
                    for (i, (a, b)) in out.iter().zip(&y1).enumerate() {
                        assert!(
                            (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                            "{precision} {kernel} {what} of {n}, output {i}: {a} vs {b}"
                        );
                    }
                    for (a, b) in gate.iter().zip(&g1) {
                        assert!((a - b).abs() <= 1e-6, "{precision} {kernel} {what} of {n}: gating {a} vs {b}");
                    }
                }
            }
        }
    }
}

#[test]
fn a_kernel_this_cpu_lacks_is_refused_and_the_old_one_kept() {
    let p = MannParameters::random(odd_config(), 1);
    let mut net = Mann::new(&p, Precision::F32).unwrap();
    assert_eq!(net.kernel(), Kernel::detect());
    for k in Kernel::ALL {
        let before = net.kernel();
        match net.set_kernel(k) {
            Ok(()) => assert!(k.is_available() && net.kernel() == k),
            Err(e) => {
                assert!(!k.is_available() && net.kernel() == before);
                assert!(e.to_string().contains(k.name()), "{e}");
            }
        }
    }
}

#[test]
fn per_character_work_runs_on_the_evaluators_threads_in_its_split() {
    let p = MannParameters::random(MannConfig::paper_io(4, 64), 5);
    let net = Mann::new(&p, Precision::F32).unwrap();
    for (threads, n) in [(1, 7), (2, 7), (3, 10), (2, 1)] {
        let crowd = CrowdEvaluator::new(&net, n, threads).unwrap();
        // Each item records the chunk start it was given; its rows their item.
        let mut items = vec![(usize::MAX, usize::MAX); n];
        let mut rows = vec![0.0f32; n * 3];
        crowd
            .for_each_chunk_with_rows(&mut items, &mut rows, &|first, chunk, chunk_rows| {
                assert_eq!(chunk_rows.len(), chunk.len() * 3);
                for (i, (item, row)) in chunk.iter_mut().zip(chunk_rows.chunks_exact_mut(3)).enumerate() {
                    *item = (first, first + i);
                    row.fill((first + i) as f32);
                }
            })
            .unwrap();
        let per = n.div_ceil(crowd.threads());
        for (i, &(first, index)) in items.iter().enumerate() {
            assert_eq!(index, i, "{threads} threads: item {i} visited once, in place");
            assert_eq!(first, i / per * per, "{threads} threads: item {i} in the evaluation's split");
        }
        assert!(rows.chunks_exact(3).enumerate().all(|(i, r)| r.iter().all(|&v| v == i as f32)));
        let mut counts = vec![0u32; n];
        crowd.for_each_chunk(&mut counts, &|_, chunk| chunk.iter_mut().for_each(|c| *c += 1));
        assert!(counts.iter().all(|&c| c == 1));
        // Rows that are not a whole number per item are refused before any
        // work (for one item, any length is whole).
        if n == 1 {
            continue;
        }
        let mut bad = vec![0.0f32; n * 3 + 1];
        let ran = std::sync::atomic::AtomicBool::new(false);
        let e = crowd.for_each_chunk_with_rows(&mut items, &mut bad, &|_, _, _| {
            ran.store(true, std::sync::atomic::Ordering::Relaxed);
        });
        assert!(e.is_err() && !ran.into_inner());
    }
}

/// One character's step split between threads (`Mann::set_threads`, and a
/// crowd of one) is bit for bit the one-thread step, for every kernel here,
/// f32 and f16 weights, a MANN and a PFNN, 2 and 3 threads; a size whose
/// rows do not divide evenly (an odd output layer) included.
#[test]
#[cfg_attr(target_family = "wasm", ignore = "threads: wasm32 runs every pool on the calling thread")]
fn one_character_on_several_threads_is_bit_for_bit_one_thread() {
    for config in [MannConfig::paper_io(4, 64), MannConfig::paper_pfnn(40), odd_config()] {
        let p = MannParameters::random(config, 23);
        for precision in [Precision::F32, Precision::F16] {
            for kernel in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
                let mut one = Mann::new(&p, precision).unwrap();
                one.set_kernel(kernel).unwrap();
                let (ri, o, k) = (one.row_inputs(), one.config().outputs, one.config().experts);
                let rows = 6;
                let mut x = common::inputs(&p, rows, 4);
                if one.kind() == ModelKind::Pfnn {
                    // Phase after the features of each row.
                    x = x
                        .chunks_exact(ri - 1)
                        .enumerate()
                        .flat_map(|(i, r)| r.iter().copied().chain([i as f32 * 0.17]))
                        .collect();
                }
                let mut s = one.scratch();
                for threads in [2, 3] {
                    let mut many = one.clone();
                    many.set_threads(threads).unwrap();
                    assert_eq!((many.threads(), one.threads()), (threads, 1));
                    let mut crowd = CrowdEvaluator::new(&one, 1, threads).unwrap();
                    for r in 0..rows {
                        let xr = &x[r * ri..(r + 1) * ri];
                        let (mut y1, mut g1) = (vec![0.0; o], vec![0.0; k]);
                        one.evaluate(xr, &mut y1, &mut g1, &mut s).unwrap();
                        let (mut y2, mut g2) = (vec![f32::NAN; o], vec![f32::NAN; k]);
                        many.evaluate(xr, &mut y2, &mut g2, &mut s).unwrap();
                        let (mut y3, mut g3) = (vec![f32::NAN; o], vec![f32::NAN; k]);
                        crowd.evaluate(&one, xr, &mut y3, &mut g3).unwrap();
                        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        let what = format!("{:?} {precision} {kernel} {threads} threads row {r}", one.kind());
                        assert_eq!(bits(&y2), bits(&y1), "{what}: set_threads output");
                        assert_eq!(bits(&g2), bits(&g1), "{what}: set_threads gating");
                        assert_eq!(bits(&y3), bits(&y1), "{what}: crowd of one output");
                        assert_eq!(bits(&g3), bits(&g1), "{what}: crowd of one gating");
                    }
                    // Wrong sizes stay errors on the threaded path.
                    assert!(many.evaluate(&x[..ri], &mut vec![0.0; o + 1], &mut vec![0.0; k], &mut s).is_err());
                    assert!(crowd.evaluate(&one, &x[..ri], &mut vec![0.0; o], &mut vec![0.0; k + 1]).is_err());
                }
            }
        }
    }
}

/// Clones share the threads; one evaluating while another holds them runs
/// alone, with the same result.
#[test]
#[cfg_attr(target_family = "wasm", ignore = "threads: wasm32 runs every pool on the calling thread")]
fn clones_share_the_threads_and_never_wait_for_each_other() {
    let p = MannParameters::random(MannConfig::paper_io(4, 64), 5);
    let mut net = Mann::new(&p, Precision::F32).unwrap();
    net.set_threads(2).unwrap();
    let x = common::inputs(&p, 1, 9);
    let (o, k) = (net.config().outputs, net.config().experts);
    let mut want = vec![0.0; o];
    net.evaluate(&x, &mut want, &mut vec![0.0; k], &mut net.scratch()).unwrap();
    std::thread::scope(|scope| {
        for _ in 0..4 {
            let (net, x, want) = (net.clone(), &x, &want);
            scope.spawn(move || {
                let mut s = net.scratch();
                for _ in 0..50 {
                    let mut y = vec![0.0; o];
                    net.evaluate(x, &mut y, &mut vec![0.0; k], &mut s).unwrap();
                    assert_eq!(&y, want);
                }
            });
        }
    });
}
