use super::*;
use rand::{Rng, SeedableRng};

/// `init + sum_t A_t B_t` by a naive loop in f64 on the same strided views.
fn naive(
    m: usize,
    n: usize,
    terms: &[Term<'_, f32>],
    c0: &[f32],
    ldc: usize,
    init: Init<'_, f32>,
) -> Vec<f64> {
    let mut want = vec![0.0f64; m * n];
    for i in 0..m {
        for j in 0..n {
            let mut v = match init {
                Init::Zero => 0.0,
                Init::Keep => c0[i * ldc + j] as f64,
                Init::ColumnBias(b) => b[j] as f64,
                Init::RowBias(b) => b[i] as f64,
            };
            for t in terms {
                for p in 0..t.k {
                    v += t.a[i * t.rsa + p * t.csa] as f64 * t.b[p * t.ldb + j] as f64;
                }
            }
            want[i * n + j] = v;
        }
    }
    want
}

/// Random `A` (`m x k`) and `B` (`k x n`) for each inner dimension of `ks`, in `[-1, 1)`.
fn random_operands(
    rng: &mut rand_chacha::ChaCha8Rng,
    m: usize,
    n: usize,
    ks: &[usize],
) -> Vec<(Vec<f32>, Vec<f32>)> {
    let mut draw = |len: usize| (0..len).map(|_| rng.gen_range(-1.0..1.0)).collect();
    ks.iter().map(|&k| (draw(m * k), draw(k * n))).collect()
}

/// The terms of `mats`: `A` read row-major, or as the transpose of a `k x m` matrix (`a_t`).
fn terms_of<'a>(
    mats: &'a [(Vec<f32>, Vec<f32>)],
    m: usize,
    n: usize,
    ks: &[usize],
    a_t: bool,
) -> Vec<Term<'a, f32>> {
    (mats.iter().zip(ks))
        .map(|((a, b), &k)| match a_t {
            true => Term::transposed(a, m, k, b, n),
            false => Term::new(a, k, k, b, n),
        })
        .collect()
}

/// Every shape class of the engine and of the batched query (and the tile remainders)
/// against the naive sum: `A` plain and transposed, one to four terms, every start, `C`
/// rows with padding that must stay untouched; through [`sum`] (6-row tiles), through
/// [`sum_rows`] (5-row groups, with and without the tiles, the epilogue seeing each group
/// once, in order) and through the portable [`sum_by_products`] on every machine.
#[test]
fn sums_of_products_match_the_naive_sums() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let shapes: &[(usize, usize, &[usize])] = &[
        (128, 50, &[50]),
        (128, 50, &[5, 50]),
        (128, 50, &[50, 50, 50]),
        (128, 5, &[50, 50, 50, 50]),
        (50, 50, &[128]),
        (5, 50, &[128]),
        (128, 150, &[50]),
        (128, 1, &[50]),
        (150, 64, &[4, 50]),
        (2, 64, &[150, 50]),
        (7, 17, &[3]),
        (1, 1, &[1]),
        (3, 4, &[0]),
        (61, 65, &[9]),
        (13, 70, &[3, 0, 17]),
    ];
    for &(m, n, ks) in shapes {
        for a_t in [false, true] {
            for start in 0..4 {
                let mats = random_operands(&mut rng, m, n, ks);
                let terms = terms_of(&mats, m, n, ks, a_t);
                let bias: Vec<f32> = (0..m.max(n)).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let init = match start {
                    0 => Init::Zero,
                    1 => Init::Keep,
                    2 => Init::ColumnBias(&bias[..n]),
                    _ => Init::RowBias(&bias[..m]),
                };
                let ldc = n + 3;
                let c0: Vec<f32> = (0..m * ldc).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let want = naive(m, n, &terms, &c0, ldc, init);
                let ktot: usize = ks.iter().sum();
                let close = |name: &str, got: &[f32], ld: usize| {
                    for i in 0..m {
                        for j in 0..ld {
                            let g = got[i * ld + j];
                            if j >= n {
                                assert_eq!(g, c0[i * ld + j], "{name}: padding touched");
                            } else {
                                let w = want[i * n + j];
                                assert!(
                                    (g as f64 - w).abs() <= 1e-5 * (1.0 + ktot as f64),
                                    "{name} {m}x{n} {ks:?} a_t {a_t} start {start} ({i}, {j}): {g} vs {w} [{}]",
                                    kernel_name()
                                );
                            }
                        }
                    }
                };
                let mut got = c0.clone();
                sum(m, n, &terms, &mut got, ldc, init);
                close("sum", &got, ldc);
                let mut fallback = c0.clone();
                // SAFETY: the buffers hold exactly the views described.
                unsafe {
                    sum_by_products(
                        Sum {
                            m,
                            n,
                            terms: &terms,
                            init,
                        },
                        fallback.as_mut_ptr(),
                        ldc,
                    )
                };
                close("portable", &fallback, ldc);
                // Rows of `C` contiguous for the row-group driver.
                let packed: Vec<f32> = (0..m)
                    .flat_map(|i| c0[i * ldc..i * ldc + n].to_vec())
                    .collect();
                for tiles in [false, true] {
                    let mut got = packed.clone();
                    let mut seen = Vec::new();
                    let check_group = |i0: usize, rows: &mut [f32]| {
                        seen.push((i0, rows.len() / n.max(1)));
                        for (r, row) in rows.chunks(n).enumerate() {
                            for (j, g) in row.iter().enumerate() {
                                let w = want[(i0 + r) * n + j];
                                assert!((*g as f64 - w).abs() <= 1e-5 * (1.0 + ktot as f64));
                            }
                        }
                    };
                    if tiles {
                        sum_rows::<true, 5>(m, n, &terms, &mut got, init, check_group);
                    } else {
                        sum_rows::<false, 5>(m, n, &terms, &mut got, init, check_group);
                    }
                    let groups: Vec<(usize, usize)> =
                        (0..m).step_by(5).map(|i0| (i0, (m - i0).min(5))).collect();
                    if n > 0 {
                        assert_eq!(seen, groups, "each group once, in order");
                    }
                }
            }
        }
    }
}

#[test]
#[should_panic(expected = "does not fit")]
fn a_term_too_short_for_the_shape_is_refused() {
    // A 2 x 5 A needs 10 values (row stride 5).
    let (a, b) = (vec![0.0f32; 9], vec![0.0f32; 10]);
    let mut c = vec![0.0f32; 4];
    sum(2, 2, &[Term::new(&a, 5, 5, &b, 2)], &mut c, 2, Init::Zero);
}

/// The register tiles (AVX2 or AVX-512, whichever this processor runs) compute each entry as
/// `init`, then one fused multiply-add per term and inner index, in order: [`sum`] equals that
/// sequence worked out here with `f32::mul_add`, bit for bit, for every start, `A` plain and
/// transposed, tile remainders in both directions. (On a processor without either, [`sum`]
/// is `matrixmultiply`'s and only the tolerance test above applies.)
#[test]
fn the_tiles_add_in_order_with_fused_multiply_adds() {
    if kernel_name() == "matrixmultiply" {
        return;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
    for &(m, n, ks) in &[
        (128usize, 50usize, &[5usize, 50][..]),
        (13, 70, &[3, 0, 17][..]),
        (7, 9, &[50][..]),
    ] {
        for a_t in [false, true] {
            for start in 0..4 {
                let mats = random_operands(&mut rng, m, n, ks);
                let terms = terms_of(&mats, m, n, ks, a_t);
                let bias: Vec<f32> = (0..m.max(n)).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let ldc = n + 2;
                let c0: Vec<f32> = (0..m * ldc).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let init = match start {
                    0 => Init::Zero,
                    1 => Init::Keep,
                    2 => Init::ColumnBias(&bias[..n]),
                    _ => Init::RowBias(&bias[..m]),
                };
                let mut got = c0.clone();
                sum(m, n, &terms, &mut got, ldc, init);
                for i in 0..m {
                    for j in 0..n {
                        let mut v = match init {
                            Init::Zero => 0.0f32,
                            Init::Keep => c0[i * ldc + j],
                            Init::ColumnBias(b) => b[j],
                            Init::RowBias(b) => b[i],
                        };
                        for t in &terms {
                            for p in 0..t.k {
                                v = t.a[i * t.rsa + p * t.csa].mul_add(t.b[p * t.ldb + j], v);
                            }
                        }
                        assert_eq!(
                            got[i * ldc + j].to_bits(),
                            v.to_bits(),
                            "{} {m}x{n} {ks:?} a_t {a_t} start {start} ({i}, {j})",
                            kernel_name()
                        );
                    }
                }
            }
        }
    }
}
