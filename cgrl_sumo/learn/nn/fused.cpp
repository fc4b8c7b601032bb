#include <torch/extension.h>
#include <algorithm>
#include <cmath>
#include <vector>

// Fused GATv2 attention over the pairs of a batch of small graphs (forward and backward).
// Pairs are sorted by target (rowptr gives each target's segment); every target has >= 1 pair.
// both: (V, 2 H C) float32 contiguous, W_l x | W_r x per row (sources | targets); att: (H, C);
// source: (E,) int64; log_weight: (E,) or empty. Row r of x_l is both + r * 2HC, of x_r both + r * 2HC + HC.

// a * b + c rounded once (an FMA): written where the source wants one. The build turns off
// contraction (-ffp-contract=off), so every other a * b + c rounds twice, on every machine.
inline float mul_add(float a, float b, float c) { return std::fma(a, b, c); }

// sum_c a[c] b[c] in an order the source fixes: eight lanes (c mod 8, one AVX2 register)
// summed in a fixed tree, whatever the compiler vectorises; the same bits on every machine
inline float dot_fixed(const float* __restrict__ a, const float* __restrict__ b, int64_t n) {
  float lane[8] = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
  int64_t c = 0;
  for (; c + 8 <= n; c += 8)
    for (int k = 0; k < 8; ++k) lane[k] += a[c + k] * b[c + k];
  for (int k = 0; c < n; ++c, ++k) lane[k] += a[c] * b[c];
  return ((lane[0] + lane[4]) + (lane[2] + lane[6])) + ((lane[1] + lane[5]) + (lane[3] + lane[7]));
}

std::vector<torch::Tensor> gatv2_forward(torch::Tensor both, torch::Tensor att, torch::Tensor rowptr, torch::Tensor source,
                                         torch::Tensor log_weight, double slope) {
  const int64_t V = both.size(0), H = att.size(0), C = att.size(1), E = source.size(0), R = 2 * H * C;
  auto out = torch::zeros({V, H, C}, both.options());
  auto alpha = torch::empty({E, H}, both.options());
  const float* xl = both.data_ptr<float>();
  const float* xr = xl + H * C;
  const float* a = att.data_ptr<float>();
  const int64_t* rp = rowptr.data_ptr<int64_t>();
  const int64_t* src = source.data_ptr<int64_t>();
  const bool weighted = log_weight.numel() > 0;
  const float* lw = weighted ? log_weight.data_ptr<float>() : nullptr;
  float* o = out.data_ptr<float>();
  float* al = alpha.data_ptr<float>();
  const float s = static_cast<float>(slope);
  const int64_t HC = H * C;
  std::vector<float> score, act(HC);
  for (int64_t i = 0; i < V; ++i) {
    const int64_t begin = rp[i], end = rp[i + 1];
    score.resize((end - begin) * H);
    const float* __restrict__ ri = xr + i * R;
    for (int64_t e = begin; e < end; ++e) {  // the scores of every head: (e - begin) H + h
      const float* __restrict__ lj = xl + src[e] * R;
      float* __restrict__ v = act.data();
      for (int64_t k = 0; k < HC; ++k) {  // LeakyReLU(x_r i + x_l j), elementwise and branch-free: vectorised
        const float u = ri[k] + lj[k];
        v[k] = std::max(u, 0.f) + s * std::min(u, 0.f);
      }
      float* __restrict__ sc = score.data() + (e - begin) * H;
      for (int64_t h = 0; h < H; ++h) sc[h] = 0.f;
      // each head's dot product with att in channel order, one chain of FMAs per head (as a
      // scalar loop computes it); the heads' chains interleave, so their latencies overlap
      for (int64_t c = 0; c < C; ++c)
        for (int64_t h = 0; h < H; ++h) sc[h] = mul_add(a[h * C + c], v[h * C + c], sc[h]);
      if (weighted)
        for (int64_t h = 0; h < H; ++h) sc[h] += lw[e];
    }
    for (int64_t h = 0; h < H; ++h) {
      float peak = -INFINITY;
      for (int64_t e = begin; e < end; ++e) {
        const float v = score[(e - begin) * H + h];
        peak = v > peak ? v : peak;
      }
      float total = 0.f;
      for (int64_t e = begin; e < end; ++e) {
        const float w = std::exp(score[(e - begin) * H + h] - peak);
        score[(e - begin) * H + h] = w;
        total += w;
      }
      float* __restrict__ oi = o + (i * H + h) * C;
      for (int64_t e = begin; e < end; ++e) {
        const float w = score[(e - begin) * H + h] / total;
        al[e * H + h] = w;
        const float* __restrict__ lj = xl + src[e] * R + h * C;
#pragma omp simd
        for (int64_t c = 0; c < C; ++c) oi[c] += w * lj[c];
      }
    }
  }
  return {out, alpha};
}

std::vector<torch::Tensor> gatv2_backward(torch::Tensor grad_out, torch::Tensor both, torch::Tensor att, torch::Tensor rowptr,
                                          torch::Tensor source, torch::Tensor alpha, bool weighted, double slope) {
  const int64_t V = both.size(0), H = att.size(0), C = att.size(1), E = source.size(0), R = 2 * H * C;
  auto g_both = torch::zeros_like(both), g_att = torch::zeros_like(att);
  auto g_lw = weighted ? torch::zeros({E}, both.options()) : torch::empty({0}, both.options());
  const float* go = grad_out.data_ptr<float>();
  const float* xl = both.data_ptr<float>();
  const float* xr = xl + H * C;
  const float* a = att.data_ptr<float>();
  const int64_t* rp = rowptr.data_ptr<int64_t>();
  const int64_t* src = source.data_ptr<int64_t>();
  const float* al = alpha.data_ptr<float>();
  float* gxl = g_both.data_ptr<float>();
  float* gxr = gxl + H * C;
  float* ga = g_att.data_ptr<float>();
  float* glw = weighted ? g_lw.data_ptr<float>() : nullptr;
  const float s = static_cast<float>(slope);
  std::vector<float> galpha;
  for (int64_t i = 0; i < V; ++i) {
    const int64_t begin = rp[i], end = rp[i + 1];
    galpha.resize(end - begin);
    for (int64_t h = 0; h < H; ++h) {
      const float* __restrict__ gi = go + (i * H + h) * C;
      float dot = 0.f;  // sum_e alpha_e * galpha_e
      for (int64_t e = begin; e < end; ++e) {
        const int64_t j = src[e];
        const float* __restrict__ lj = xl + j * R + h * C;
        float* __restrict__ glj = gxl + j * R + h * C;
        const float w = al[e * H + h];
        const float g = dot_fixed(gi, lj, C);
#pragma omp simd
        for (int64_t c = 0; c < C; ++c) glj[c] += w * gi[c];
        galpha[e - begin] = g;
        dot += w * g;
      }
      const float* __restrict__ ri = xr + i * R + h * C;
      float* __restrict__ gri = gxr + i * R + h * C;
      const float* __restrict__ ah = a + h * C;
      float* __restrict__ gah = ga + h * C;
      for (int64_t e = begin; e < end; ++e) {
        const int64_t j = src[e];
        const float gs = al[e * H + h] * (galpha[e - begin] - dot);  // softmax backward
        if (weighted) glw[e] += gs;
        const float* __restrict__ lj = xl + j * R + h * C;
        float* __restrict__ glj = gxl + j * R + h * C;
#pragma omp simd
        for (int64_t c = 0; c < C; ++c) {
          const float u = ri[c] + lj[c];
          const float slope_c = u > 0.f ? 1.f : s;
          gah[c] += gs * slope_c * u;
          const float d = gs * ah[c] * slope_c;
          gri[c] += d;
          glj[c] += d;
        }
      }
    }
  }
  return {g_both, g_att, g_lw};
}


// ---------------------------------------------------------------------------------------------
// The whole Q-network (encoder, masked-mean readout, FC layers, plain or dueling head) as one
// forward and one backward (qnetwork.py's GraphEncoder and QHead, the same maths), so a forward
// is one op from Python instead of ~90 and autograd records one node instead of ~90. Graph-local
// work (normalisation, propagation, ReLU + LayerNorm, masks, pooling) runs as plain loops;
// products of a layer's weights go to at::mm.
//
// cfg: {kind (0 gcn, 1 gat, 2 gcn-gat), heads, slope, ln_eps, gcnii_alpha, beta_1, beta_2,
//       ego_mean, dueling, weighted}
// params, by kind (qnetwork.py's fused_parameters): project W, b; then
//   gcn:     conv_a W, b, norm_a w, b, conv_b W, b
//   gat:     gat_a Wl, bl, Wr, br, att, bias, norm_a w, b, gat_b Wl, bl, Wr, br, att, bias
//   gcn-gat: conv_a W, norm_a w, b, conv_b W, gat_a (6), norm_b w, b, gat_b (6)
//   head:    fc1 W, b, fc2 W, b, then value W, b, advantage W, b (dueling) or head W, b
// features (B, N, F) float32 with column 0 the presence flag; adjacency (B, N, N), no self-loops.
// ---------------------------------------------------------------------------------------------

namespace {

using torch::Tensor;

// One batch's graph structure, on the rows the network computes: every present row, and any
// absent row with an edge (none in an observation; the set is closed under "reads from", so
// Q is exact whatever the adjacency). Rows are compact: row p of every (P, C) tensor is the
// batch's flat row row[p] = b N + i, graph by graph in order.
struct Graphs {
  int64_t B, N, P;
  Tensor row, first;  // (P,) b N + i of each computed row; (B + 1,) each graph's rows [first[b], first[b+1])
  Tensor mask;        // (P,) 1 present, 0 absent
  Tensor norm, inv_sqrt;  // Ã (P, N): column k is row first[b] + k of the same graph; d^-1/2 (P,)
  Tensor rowptr, source, log_weight, weight;  // attention pairs over computed rows (self-loops included)
  std::vector<int64_t> graph;  // the graph of each computed row (index() fills it from first)
  const int64_t* offsets = nullptr;  // first's data

  void index() {
    offsets = first.data_ptr<int64_t>();
    graph.assign(P, 0);
    for (int64_t b = 0; b < B; ++b)
      for (int64_t p = offsets[b]; p < offsets[b + 1]; ++p) graph[p] = b;
  }
  int64_t start(int64_t p) const { return offsets[graph[p]]; }  // its graph's first row
  int64_t count(int64_t p) const { return offsets[graph[p] + 1] - offsets[graph[p]]; }  // its graph's rows
};

Graphs prepare(const Tensor& features, const Tensor& adjacency, bool gcn, bool gat, bool weighted, Tensor& f_rows) {
  Graphs g;
  g.B = features.size(0), g.N = features.size(1);
  const int64_t B = g.B, N = g.N, F = features.size(2);
  const float* f = features.data_ptr<float>();
  const float* a = adjacency.data_ptr<float>();
  std::vector<int64_t> row, first(B + 1, 0);
  std::vector<float> mask;
  for (int64_t b = 0; b < B; ++b) {
    for (int64_t i = 0; i < N; ++i) {
      const int64_t v = b * N + i;
      bool used = f[v * F] > 0.5f;
      for (int64_t j = 0; j < N && !used; ++j) used = a[v * N + j] != 0.f || a[(b * N + j) * N + i] != 0.f;
      if (used) row.push_back(v), mask.push_back(f[v * F] > 0.5f ? 1.f : 0.f);
    }
    first[b + 1] = static_cast<int64_t>(row.size());
  }
  const int64_t P = g.P = static_cast<int64_t>(row.size());
  auto longs = features.options().dtype(torch::kLong);
  g.row = torch::empty({P}, longs), g.first = torch::empty({B + 1}, longs), g.mask = torch::empty({P}, features.options());
  std::copy(row.begin(), row.end(), g.row.data_ptr<int64_t>());
  std::copy(first.begin(), first.end(), g.first.data_ptr<int64_t>());
  std::copy(mask.begin(), mask.end(), g.mask.data_ptr<float>());
  f_rows = torch::empty({P, F}, features.options());
  for (int64_t p = 0; p < P; ++p) std::copy(f + row[p] * F, f + (row[p] + 1) * F, f_rows.data_ptr<float>() + p * F);
  g.index();
  if (gcn) {  // Ã = D^-1/2 (A + I) D^-1/2; a computed row's edges all lead to computed rows
    g.norm = torch::zeros({P, N}, features.options());
    g.inv_sqrt = torch::empty({P}, features.options());
    float* n = g.norm.data_ptr<float>();
    float* s = g.inv_sqrt.data_ptr<float>();
    for (int64_t p = 0; p < P; ++p) {
      float d = 1.f;
      for (int64_t j = 0; j < N; ++j) d += a[row[p] * N + j];
      s[p] = 1.f / std::sqrt(d);
    }
    for (int64_t p = 0; p < P; ++p) {
      const int64_t b0 = g.start(p), n_b = g.count(p);
      for (int64_t k = 0; k < n_b; ++k) {
        const int64_t q = b0 + k;
        n[p * N + k] = s[p] * (a[row[p] * N + row[q] % N] + (q == p ? 1.f : 0.f)) * s[q];
      }
    }
  }
  if (gat) {  // pairs sorted by target, then source, as attention_pairs
    std::vector<int64_t> src;
    std::vector<float> lw, w;
    g.rowptr = torch::empty({P + 1}, longs);
    int64_t* rp = g.rowptr.data_ptr<int64_t>();
    rp[0] = 0;
    for (int64_t p = 0; p < P; ++p) {
      const int64_t b0 = g.start(p), b1 = b0 + g.count(p);
      for (int64_t q = b0; q < b1; ++q) {
        const float wpq = q == p ? 1.f : a[row[p] * N + row[q] % N];
        if (wpq > 0.f) {
          src.push_back(q);
          if (weighted) lw.push_back(std::log(std::max(wpq, 1e-12f))), w.push_back(wpq);
        }
      }
      rp[p + 1] = static_cast<int64_t>(src.size());
    }
    const int64_t E = static_cast<int64_t>(src.size());
    g.source = torch::empty({E}, longs);
    std::copy(src.begin(), src.end(), g.source.data_ptr<int64_t>());
    g.log_weight = torch::empty({weighted ? E : 0}, features.options());
    g.weight = torch::empty({weighted ? E : 0}, features.options());
    if (weighted) {
      std::copy(lw.begin(), lw.end(), g.log_weight.data_ptr<float>());
      std::copy(w.begin(), w.end(), g.weight.data_ptr<float>());
    }
  }
  return g;
}

Tensor linear(const Tensor& x, const Tensor& w, const Tensor& b) { return at::addmm(b, x, w.t()); }

// Elementwise helpers as loops: a tensor-by-float op through ATen wraps the float as a double
// tensor and converts it (two more ops), a bool mask multiplies with a cast.
Tensor& scale_(Tensor& t, float a) {  // t *= a
  float* d = t.data_ptr<float>();
  for (int64_t k = 0, n = t.numel(); k < n; ++k) d[k] *= a;
  return t;
}

Tensor scaled(const Tensor& x, float a) {  // a * x
  Tensor y = torch::empty_like(x);
  const float* xs = x.data_ptr<float>();
  float* ys = y.data_ptr<float>();
  for (int64_t k = 0, n = x.numel(); k < n; ++k) ys[k] = a * xs[k];
  return y;
}

void axpy_(Tensor& y, const Tensor& x, float a) {  // y += a x
  const float* xs = x.data_ptr<float>();
  float* ys = y.data_ptr<float>();
  for (int64_t k = 0, n = y.numel(); k < n; ++k) ys[k] += a * xs[k];
}

Tensor& relu_grad_(Tensor& d, const Tensor& y) {  // d where y > 0, else 0 (y the ReLU's output or input)
  const float* ys = y.data_ptr<float>();
  float* ds = d.data_ptr<float>();
  for (int64_t k = 0, n = d.numel(); k < n; ++k) ds[k] = ys[k] > 0.f ? ds[k] : 0.f;
  return d;
}

// y = scale * Ã x + shift * x0 per graph (x0 may be undefined); x (P, C)
Tensor propagate(const Graphs& g, const Tensor& x, float scale, const Tensor& x0, float shift) {
  const int64_t N = g.N, C = x.size(1);
  Tensor y = x0.defined() ? scaled(x0, shift) : torch::zeros_like(x);
  const float* n = g.norm.data_ptr<float>();
  const float* xs = x.data_ptr<float>();
  float* ys = y.data_ptr<float>();
  for (int64_t p = 0; p < g.P; ++p) {
    const int64_t b0 = g.start(p), n_b = g.count(p);
    float* __restrict__ yp = ys + p * C;
    for (int64_t k = 0; k < n_b; ++k) {
      const float c = scale * n[p * N + k];
      if (c == 0.f) continue;
      const float* __restrict__ xq = xs + (b0 + k) * C;
#pragma omp simd
      for (int64_t i = 0; i < C; ++i) yp[i] += c * xq[i];
    }
  }
  return y;
}

// scale * Ã^T dy per graph (the gradient of propagate's x); adds scale * dy x^T into g_norm when
// defined (x is read for that only)
Tensor propagate_backward(const Graphs& g, const Tensor& dy, const Tensor& x, float scale, Tensor& g_norm) {
  const int64_t N = g.N, C = dy.size(1);
  Tensor dx = torch::zeros_like(dy);
  const float* n = g.norm.data_ptr<float>();
  const float* d = dy.data_ptr<float>();
  float* dxs = dx.data_ptr<float>();
  float* gn = g_norm.defined() ? g_norm.data_ptr<float>() : nullptr;
  const float* xs = gn ? x.data_ptr<float>() : nullptr;
  for (int64_t p = 0; p < g.P; ++p) {
    const int64_t b0 = g.start(p), n_b = g.count(p);
    const float* __restrict__ dp = d + p * C;
    for (int64_t k = 0; k < n_b; ++k) {
      if (gn) {
        const float* __restrict__ xq = xs + (b0 + k) * C;
        gn[p * N + k] += scale * dot_fixed(dp, xq, C);
      }
      const float c = scale * n[p * N + k];
      if (c == 0.f) continue;
      float* __restrict__ dxq = dxs + (b0 + k) * C;
#pragma omp simd
      for (int64_t i = 0; i < C; ++i) dxq[i] += c * dp[i];
    }
  }
  return dx;
}

// dL/dA from dL/dÃ through Ã = s_p (A + I)_pq s_q, s = (rowsum(A + I))^-1/2, into g_adj's entries
// between computed rows (every edge is there)
void normalize_backward(const Graphs& g, const Tensor& adjacency, const Tensor& g_norm, Tensor& g_adj) {
  const int64_t N = g.N, P = g.P;
  const float* a = adjacency.data_ptr<float>();
  const int64_t* row = g.row.data_ptr<int64_t>();
  const float* s = g.inv_sqrt.data_ptr<float>();
  const float* gn = g_norm.data_ptr<float>();
  float* ga = g_adj.data_ptr<float>();
  std::vector<float> g_s(P, 0.f);  // dL/ds
  for (int64_t p = 0; p < P; ++p) {
    const int64_t b0 = g.start(p), n_b = g.count(p);
    for (int64_t k = 0; k < n_b; ++k) {
      const int64_t q = b0 + k;
      const float ahat = a[row[p] * N + row[q] % N] + (q == p ? 1.f : 0.f);
      g_s[p] += gn[p * N + k] * ahat * s[q];
      g_s[q] += gn[p * N + k] * ahat * s[p];
    }
  }
  for (int64_t p = 0; p < P; ++p) {
    const int64_t b0 = g.start(p), n_b = g.count(p);
    const float g_d = -0.5f * s[p] * s[p] * s[p] * g_s[p];  // dL/dd_p, d_p = sum_q Â_pq
    for (int64_t k = 0; k < n_b; ++k) ga[row[p] * N + row[b0 + k] % N] += gn[p * N + k] * s[p] * s[b0 + k] + g_d;
  }
}

// One row's LayerNorm without affine, of ReLU(x) when relu: writes x_hat, returns 1/std
float norm_row(const float* __restrict__ x, int64_t C, float eps, bool relu, float* __restrict__ x_hat) {
  const auto in = [&](int64_t k) { return relu ? std::max(x[k], 0.f) : x[k]; };
  float mean = 0.f, var = 0.f;
  for (int64_t k = 0; k < C; ++k) mean += in(k);
  mean /= C;
  for (int64_t k = 0; k < C; ++k) var += (in(k) - mean) * (in(k) - mean);
  const float r = 1.f / std::sqrt(var / C + eps);
  for (int64_t k = 0; k < C; ++k) x_hat[k] = (in(k) - mean) * r;
  return r;
}

// LayerNorm(ReLU(x)) over rows (affine w, b); saves x_hat and 1/std (x itself gives the ReLU's mask).
// Rows go in blocks of R: each row's mean and variance are summed in order, as one chain, but the
// block's R chains interleave, so the adds' latency overlaps (the same bits as row by row).
template <int R>
void relu_norm_rows(const float* __restrict__ xs, const float* __restrict__ ws, const float* __restrict__ bs, int64_t C,
                    float eps, float* __restrict__ ys, float* __restrict__ hs, float* __restrict__ rs) {
  float mean[R] = {}, var[R] = {}, r[R];
  for (int64_t k = 0; k < C; ++k)
    for (int j = 0; j < R; ++j) mean[j] += std::max(xs[j * C + k], 0.f);
  for (int j = 0; j < R; ++j) mean[j] /= C;
  for (int64_t k = 0; k < C; ++k)
    for (int j = 0; j < R; ++j) {
      const float u = std::max(xs[j * C + k], 0.f) - mean[j];
      var[j] += u * u;
    }
  for (int j = 0; j < R; ++j) r[j] = rs[j] = 1.f / std::sqrt(var[j] / C + eps);
  for (int j = 0; j < R; ++j)
    for (int64_t k = 0; k < C; ++k) {
      const float h = (std::max(xs[j * C + k], 0.f) - mean[j]) * r[j];
      hs[j * C + k] = h;
      ys[j * C + k] = h * ws[k] + bs[k];
    }
}

Tensor relu_norm(const Tensor& x, const Tensor& w, const Tensor& b, float eps, Tensor& x_hat, Tensor& rstd) {
  const int64_t V = x.size(0), C = x.size(1);
  Tensor y = torch::empty_like(x);
  x_hat = torch::empty_like(x), rstd = torch::empty({V}, x.options());
  const float* xs = x.data_ptr<float>();
  const float* ws = w.data_ptr<float>();
  const float* bs = b.data_ptr<float>();
  float* ys = y.data_ptr<float>();
  float* hs = x_hat.data_ptr<float>();
  float* rs = rstd.data_ptr<float>();
  int64_t v = 0;
  for (; v + 4 <= V; v += 4) relu_norm_rows<4>(xs + v * C, ws, bs, C, eps, ys + v * C, hs + v * C, rs + v);
  for (; v < V; ++v) relu_norm_rows<1>(xs + v * C, ws, bs, C, eps, ys + v * C, hs + v * C, rs + v);
  return y;
}

Tensor relu_norm_backward(const Tensor& dy, const Tensor& x, const Tensor& w, const Tensor& x_hat, const Tensor& rstd,
                          Tensor& g_w, Tensor& g_b) {
  const int64_t V = dy.size(0), C = dy.size(1);
  Tensor dx = torch::empty_like(dy);
  const float* d = dy.data_ptr<float>();
  const float* xs = x.data_ptr<float>();
  const float* ws = w.data_ptr<float>();
  const float* hs = x_hat.data_ptr<float>();
  const float* rs = rstd.data_ptr<float>();
  float* dxs = dx.data_ptr<float>();
  float* gw = g_w.data_ptr<float>();
  float* gb = g_b.data_ptr<float>();
  std::vector<float> dh(C);
  // one loop for the grads and both means, the mask in the same store: restructured (a helper
  // shared with the gate's LayerNorm) the compiler contracts other products into FMAs, and a
  // closed training loop drifts past tests/test_fast_learner.py's free-run tolerance (gat-d3qn)
  for (int64_t v = 0; v < V; ++v) {
    float m1 = 0.f, m2 = 0.f;
    for (int64_t k = 0; k < C; ++k) {
      const float dyk = d[v * C + k], hk = hs[v * C + k];
      gw[k] += dyk * hk, gb[k] += dyk;
      dh[k] = dyk * ws[k];
      m1 += dh[k], m2 += dh[k] * hk;
    }
    m1 /= C, m2 /= C;
    for (int64_t k = 0; k < C; ++k) {
      const float g = rs[v] * (dh[k] - m1 - hs[v * C + k] * m2);
      dxs[v * C + k] = xs[v * C + k] > 0.f ? g : 0.f;
    }
  }
  return dx;
}

// f(q, r) for every ordered pair of distinct present rows of one graph (the VGAE's reconstruction pairs)
template <typename Fn>
void for_present_pairs(const Graphs& g, Fn&& f) {
  const float* m = g.mask.data_ptr<float>();
  for (int64_t q = 0; q < g.P; ++q) {
    if (m[q] == 0.f) continue;
    const int64_t b0 = g.start(q), n_b = g.count(q);
    for (int64_t r = b0; r < b0 + n_b; ++r)
      if (r != q && m[r] != 0.f) f(q, r);
  }
}

struct Gat {  // one GATv2 layer's weights: Wl, bl, Wr, br, att, bias at params[at..at+5]
  Tensor w, b, att, bias;
};

Gat gat_weights(const std::vector<Tensor>& p, size_t at) {
  return {torch::cat({p[at], p[at + 2]}), torch::cat({p[at + 1], p[at + 3]}), p[at + 4].contiguous(), p[at + 5]};
}

// both = x W^T + b (P, 2HC); out = attention(both) + bias (P, HC)
Tensor gat_forward(const Graphs& g, const Tensor& x, const Gat& l, float slope, Tensor& both, Tensor& alpha) {
  both = linear(x, l.w, l.b);
  auto r = gatv2_forward(both, l.att, g.rowptr, g.source, g.log_weight, slope);
  alpha = r[1];
  return r[0].view({g.P, -1}).add_(l.bias);
}

// grads of Wl, bl, Wr, br, att, bias into grads[at..at+5]; adds dL/dlog w into g_lw when defined; returns dL/dx
Tensor gat_backward(const Graphs& g, const Tensor& dout, const Tensor& x, const Gat& l, const Tensor& both, const Tensor& alpha,
                    float slope, bool weighted, std::vector<Tensor>& grads, size_t at, Tensor& g_lw) {
  const int64_t HC = l.att.numel();
  grads[at + 5] = dout.sum(0);
  auto r = gatv2_backward(dout.view({g.P, l.att.size(0), l.att.size(1)}), both, l.att, g.rowptr, g.source, alpha,
                          weighted, slope);
  const Tensor& g_both = r[0];
  grads[at + 4] = r[1];
  if (weighted && g_lw.defined()) g_lw.add_(r[2]);
  Tensor g_w = at::mm(g_both.t(), x);  // (2HC, F)
  Tensor g_b = g_both.sum(0);
  grads[at] = g_w.narrow(0, 0, HC), grads[at + 1] = g_b.narrow(0, 0, HC);
  grads[at + 2] = g_w.narrow(0, HC, HC), grads[at + 3] = g_b.narrow(0, HC, HC);
  return at::mm(g_both, l.w);
}

void apply_mask(const Graphs& g, Tensor& x) {
  const int64_t C = x.size(1);
  const float* m = g.mask.data_ptr<float>();
  float* xs = x.data_ptr<float>();
  for (int64_t p = 0; p < g.P; ++p)
    if (m[p] == 0.f)
      for (int64_t k = 0; k < C; ++k) xs[p * C + k] = 0.f;
}

// masked mean over present rows (B, C), with the ego's row (flat row b N, zero when absent)
// before it for the ego-mean readout
Tensor readout(const Graphs& g, const Tensor& nodes, bool ego_mean) {
  const int64_t N = g.N, C = nodes.size(1), W = ego_mean ? 2 * C : C;
  Tensor e = torch::zeros({g.B, W}, nodes.options());
  const float* m = g.mask.data_ptr<float>();
  const int64_t* first = g.first.data_ptr<int64_t>();
  const int64_t* row = g.row.data_ptr<int64_t>();
  const float* x = nodes.data_ptr<float>();
  float* es = e.data_ptr<float>();
  for (int64_t b = 0; b < g.B; ++b) {
    float count = 0.f;
    float* __restrict__ eb = es + b * W + (ego_mean ? C : 0);
    for (int64_t p = first[b]; p < first[b + 1]; ++p) {
      count += m[p];
      if (m[p] == 0.f) continue;
      for (int64_t k = 0; k < C; ++k) eb[k] += m[p] * x[p * C + k];
    }
    const float inv = 1.f / std::max(count, 1.f);
    for (int64_t k = 0; k < C; ++k) eb[k] *= inv;
    if (ego_mean && first[b] < first[b + 1] && row[first[b]] == b * N)
      for (int64_t k = 0; k < C; ++k) es[b * W + k] = x[first[b] * C + k];
  }
  return e;
}

Tensor readout_backward(const Graphs& g, const Tensor& de, int64_t C, bool ego_mean) {
  const int64_t N = g.N, W = de.size(1);
  Tensor dn = torch::zeros({g.P, C}, de.options());
  const float* m = g.mask.data_ptr<float>();
  const int64_t* first = g.first.data_ptr<int64_t>();
  const int64_t* row = g.row.data_ptr<int64_t>();
  const float* d = de.data_ptr<float>();
  float* dns = dn.data_ptr<float>();
  for (int64_t b = 0; b < g.B; ++b) {
    float count = 0.f;
    for (int64_t p = first[b]; p < first[b + 1]; ++p) count += m[p];
    const float inv = 1.f / std::max(count, 1.f);
    const float* __restrict__ db = d + b * W + (ego_mean ? C : 0);
    for (int64_t p = first[b]; p < first[b + 1]; ++p)
      if (m[p] != 0.f)
        for (int64_t k = 0; k < C; ++k) dns[p * C + k] = m[p] * inv * db[k];
    if (ego_mean && first[b] < first[b + 1] && row[first[b]] == b * N)  // the masked output's gradient is masked too
      for (int64_t k = 0; k < C; ++k) dns[first[b] * C + k] += m[first[b]] * d[b * W + k];
  }
  return dn;
}

struct Cfg {
  int64_t kind;
  float slope, eps, alpha, beta1, beta2;
  bool ego_mean, dueling, weighted;
  Cfg(const std::vector<double>& c)
      : kind(static_cast<int64_t>(c[0])), slope(c[2]), eps(c[3]), alpha(c[4]), beta1(c[5]), beta2(c[6]),
        ego_mean(c[7] != 0.), dueling(c[8] != 0.), weighted(c[9] != 0.) {}
};

Tensor mapping(const Tensor& w, float beta) {  // (1 - beta) I + beta W
  Tensor m = scaled(w.contiguous(), beta);
  float* ms = m.data_ptr<float>();
  for (int64_t k = 0, n = m.size(0); k < n; ++k) ms[k * n + k] += 1.f - beta;
  return m;
}

// the dueling head: Q = V + A - mean_a A (value (B, 1), advantage (B, A), in place in advantage)
Tensor dueling(const Tensor& value, Tensor advantage) {
  const int64_t B = advantage.size(0), A = advantage.size(1);
  const float* v = value.data_ptr<float>();
  float* a = advantage.data_ptr<float>();
  for (int64_t b = 0; b < B; ++b) {
    float mean = 0.f;
    for (int64_t k = 0; k < A; ++k) mean += a[b * A + k];
    mean /= A;
    for (int64_t k = 0; k < A; ++k) a[b * A + k] += v[b] - mean;
  }
  return advantage;
}

}  // namespace

namespace {

// qnet_forward on graphs already prepared (prepare(features, adjacency, ...) gave g and f), so
// two networks on one batch (dqn_update's target and online Q on s') share the preparation
std::vector<Tensor> qnet_on(const Cfg& c, const Graphs& g, const Tensor& f, const Tensor& features, const Tensor& adjacency,
                            const std::vector<Tensor>& p, bool save) {
  Tensor x = linear(f, p[0], p[1]);  // (P, H)
  std::vector<Tensor> s;  // saved, in the order qnet_backward reads them
  Tensor nodes;
  if (c.kind == 0) {  // gcn
    Tensor p1 = at::mm(x, p[2].t());
    Tensor o1 = propagate(g, p1, 1.f, Tensor(), 0.f).add_(p[3]);
    Tensor h1, r1;
    Tensor x1 = relu_norm(o1, p[4], p[5], c.eps, h1, r1);
    Tensor p2 = at::mm(x1, p[6].t());
    nodes = propagate(g, p2, 1.f, Tensor(), 0.f).add_(p[7]);
    if (save) s = {x, p1, o1, h1, r1, x1, p2};
  } else if (c.kind == 1) {  // gat
    Gat la = gat_weights(p, 2), lb = gat_weights(p, 10);
    Tensor both_a, al_a, both_b, al_b, h1, r1;
    Tensor o1 = gat_forward(g, x, la, c.slope, both_a, al_a);
    Tensor x1 = relu_norm(o1, p[8], p[9], c.eps, h1, r1);
    nodes = gat_forward(g, x1, lb, c.slope, both_b, al_b);
    if (save) s = {x, both_a, al_a, o1, h1, r1, x1, both_b, al_b};
  } else {  // gcn-gat: GCNII, GCNII, GATv2, GATv2
    Tensor ma = mapping(p[2], c.beta1), mb = mapping(p[5], c.beta2);
    Gat la = gat_weights(p, 6), lb = gat_weights(p, 14);
    Tensor hA = propagate(g, x, 1.f - c.alpha, x, c.alpha);
    Tensor o1 = at::mm(hA, ma);
    Tensor n1, r1;
    Tensor x1 = relu_norm(o1, p[3], p[4], c.eps, n1, r1);
    Tensor hB = propagate(g, x1, 1.f - c.alpha, x, c.alpha);
    Tensor x2 = at::mm(hB, mb);
    Tensor both_a, al_a, both_b, al_b, n3, r3;
    Tensor o3 = gat_forward(g, x2, la, c.slope, both_a, al_a);
    Tensor x3 = relu_norm(o3, p[12], p[13], c.eps, n3, r3);
    nodes = gat_forward(g, x3, lb, c.slope, both_b, al_b);
    if (save) s = {x, hA, ma, o1, n1, r1, x1, hB, mb, x2, both_a, al_a, o3, n3, r3, x3, both_b, al_b};
  }
  apply_mask(g, nodes);
  const size_t h = p.size() - (c.dueling ? 8 : 6);  // the head's first parameter
  Tensor e = readout(g, nodes, c.ego_mean);
  Tensor z1 = linear(e, p[h], p[h + 1]).relu_();
  Tensor z2 = linear(z1, p[h + 2], p[h + 3]).relu_();
  Tensor q;
  if (c.dueling) {
    q = dueling(linear(z2, p[h + 4], p[h + 5]), linear(z2, p[h + 6], p[h + 7]));
  } else {
    q = linear(z2, p[h + 4], p[h + 5]);
  }
  std::vector<Tensor> out = {q};
  if (save) {
    const Tensor none = torch::empty({0}, features.options());
    auto d = [&](const Tensor& t) { return t.defined() ? t : none; };
    out.insert(out.end(), {f, adjacency, g.row, g.first, g.mask, d(g.norm), d(g.inv_sqrt), d(g.rowptr), d(g.source),
                           d(g.log_weight), d(g.weight), nodes, e, z1, z2});
    out.insert(out.end(), s.begin(), s.end());
  }
  return out;
}

Graphs prepare_for(const Cfg& c, const Tensor& features, const Tensor& adjacency, Tensor& f) {
  return prepare(features, adjacency, c.kind != 1, c.kind != 0, c.weighted, f);
}

}  // namespace

// Q (B, A); with save, the tensors qnet_backward needs after it (none otherwise; the caller hands
// qnet_backward the list without Q, so no output is held by its own backward)
std::vector<Tensor> qnet_forward(const std::vector<double>& config, Tensor features, Tensor adjacency,
                                 const std::vector<Tensor>& p, bool save) {
  const Cfg c(config);
  features = features.contiguous(), adjacency = adjacency.contiguous();
  Tensor f;
  const Graphs g = prepare_for(c, features, adjacency, f);
  return qnet_on(c, g, f, features, adjacency, p, save);
}

// grads of every parameter (params' order), then dL/dA (B, N, N) when adjacency_grad (exact
// on the entries between computed rows, where every edge is; 0 elsewhere), else an empty tensor
std::vector<Tensor> qnet_backward(const std::vector<double>& config, Tensor grad_q, const std::vector<Tensor>& saved,
                                  const std::vector<Tensor>& p, bool adjacency_grad) {
  const Cfg c(config);
  const Tensor& f = saved[0];
  const Tensor& adjacency = saved[1];
  Graphs g;
  g.B = adjacency.size(0), g.N = adjacency.size(1), g.P = f.size(0);
  g.row = saved[2], g.first = saved[3], g.mask = saved[4], g.norm = saved[5], g.inv_sqrt = saved[6];
  g.rowptr = saved[7], g.source = saved[8], g.log_weight = saved[9], g.weight = saved[10];
  g.index();
  const Tensor &nodes = saved[11], &e = saved[12], &z1 = saved[13], &z2 = saved[14];
  const auto s = [&](size_t k) -> const Tensor& { return saved[15 + k]; };
  std::vector<Tensor> grads(p.size());
  const size_t h = p.size() - (c.dueling ? 8 : 6);
  grad_q = grad_q.contiguous();
  Tensor dz2;
  if (c.dueling) {  // q = v + a - mean a
    const int64_t B = grad_q.size(0), A = grad_q.size(1);
    Tensor dv = torch::empty({B, 1}, grad_q.options()), da = torch::empty_like(grad_q);
    const float* gq = grad_q.data_ptr<float>();
    float* dvs = dv.data_ptr<float>();
    float* das = da.data_ptr<float>();
    for (int64_t b = 0; b < B; ++b) {
      float total = 0.f;
      for (int64_t k = 0; k < A; ++k) total += gq[b * A + k];
      dvs[b] = total;
      for (int64_t k = 0; k < A; ++k) das[b * A + k] = gq[b * A + k] - total / A;
    }
    grads[h + 4] = at::mm(dv.t(), z2), grads[h + 5] = dv.sum(0);
    grads[h + 6] = at::mm(da.t(), z2), grads[h + 7] = da.sum(0);
    dz2 = at::addmm(at::mm(da, p[h + 6]), dv, p[h + 4]);
  } else {
    grads[h + 4] = at::mm(grad_q.t(), z2), grads[h + 5] = grad_q.sum(0);
    dz2 = at::mm(grad_q, p[h + 4]);
  }
  relu_grad_(dz2, z2);
  grads[h + 2] = at::mm(dz2.t(), z1), grads[h + 3] = dz2.sum(0);
  Tensor dz1 = at::mm(dz2, p[h + 2]);
  relu_grad_(dz1, z1);
  grads[h] = at::mm(dz1.t(), e), grads[h + 1] = dz1.sum(0);
  Tensor de = at::mm(dz1, p[h]);
  Tensor dnodes = readout_backward(g, de, nodes.size(1), c.ego_mean);  // masked: absent rows get 0
  Tensor g_norm = adjacency_grad && c.kind != 1 ? torch::zeros_like(g.norm) : Tensor();
  Tensor g_lw = adjacency_grad && c.weighted && c.kind != 0 ? torch::zeros_like(g.log_weight) : Tensor();
  Tensor dx;  // dL/d(projected features)
  if (c.kind == 0) {
    const Tensor &x = s(0), &p1 = s(1), &o1 = s(2), &h1 = s(3), &r1 = s(4), &x1 = s(5), &p2 = s(6);
    grads[7] = dnodes.sum(0);
    Tensor dp2 = propagate_backward(g, dnodes, p2, 1.f, g_norm);
    grads[6] = at::mm(dp2.t(), x1);
    Tensor dx1 = at::mm(dp2, p[6]);
    grads[4] = torch::zeros_like(p[4]), grads[5] = torch::zeros_like(p[5]);
    Tensor do1 = relu_norm_backward(dx1, o1, p[4], h1, r1, grads[4], grads[5]);
    grads[3] = do1.sum(0);
    Tensor dp1 = propagate_backward(g, do1, p1, 1.f, g_norm);
    grads[2] = at::mm(dp1.t(), x);
    dx = at::mm(dp1, p[2]);
  } else if (c.kind == 1) {
    const Tensor &x = s(0), &both_a = s(1), &al_a = s(2), &o1 = s(3), &h1 = s(4), &r1 = s(5), &x1 = s(6), &both_b = s(7), &al_b = s(8);
    Gat la = gat_weights(p, 2), lb = gat_weights(p, 10);
    Tensor dx1 = gat_backward(g, dnodes, x1, lb, both_b, al_b, c.slope, c.weighted, grads, 10, g_lw);
    grads[8] = torch::zeros_like(p[8]), grads[9] = torch::zeros_like(p[9]);
    Tensor do1 = relu_norm_backward(dx1, o1, p[8], h1, r1, grads[8], grads[9]);
    dx = gat_backward(g, do1, x, la, both_a, al_a, c.slope, c.weighted, grads, 2, g_lw);
  } else {
    const Tensor &x = s(0), &hA = s(1), &ma = s(2), &o1 = s(3), &n1 = s(4), &r1 = s(5), &x1 = s(6), &hB = s(7), &mb = s(8),
                 &x2 = s(9), &both_a = s(10), &al_a = s(11), &o3 = s(12), &n3 = s(13), &r3 = s(14), &x3 = s(15),
                 &both_b = s(16), &al_b = s(17);
    Gat la = gat_weights(p, 6), lb = gat_weights(p, 14);
    Tensor dx3 = gat_backward(g, dnodes, x3, lb, both_b, al_b, c.slope, c.weighted, grads, 14, g_lw);
    grads[12] = torch::zeros_like(p[12]), grads[13] = torch::zeros_like(p[13]);
    Tensor do3 = relu_norm_backward(dx3, o3, p[12], n3, r3, grads[12], grads[13]);
    Tensor dx2 = gat_backward(g, do3, x2, la, both_a, al_a, c.slope, c.weighted, grads, 6, g_lw);
    // x2 = hB mb, hB = (1 - a) Ã x1 + a x
    grads[5] = at::mm(hB.t(), dx2);
    scale_(grads[5], c.beta2);
    Tensor dhB = at::mm(dx2, mb.t());
    dx = scaled(dhB, c.alpha);
    Tensor dx1 = propagate_backward(g, dhB, x1, 1.f - c.alpha, g_norm);
    grads[3] = torch::zeros_like(p[3]), grads[4] = torch::zeros_like(p[4]);
    Tensor do1 = relu_norm_backward(dx1, o1, p[3], n1, r1, grads[3], grads[4]);
    grads[2] = at::mm(hA.t(), do1);
    scale_(grads[2], c.beta1);
    Tensor dhA = at::mm(do1, ma.t());
    axpy_(dx, dhA, c.alpha);
    dx.add_(propagate_backward(g, dhA, x, 1.f - c.alpha, g_norm));
  }
  grads[0] = at::mm(dx.t(), f), grads[1] = dx.sum(0);
  Tensor g_adj = torch::empty({0}, f.options());
  if (adjacency_grad) {
    g_adj = torch::zeros_like(adjacency);
    if (g_norm.defined()) normalize_backward(g, adjacency, g_norm, g_adj);
    if (g_lw.defined()) {  // log w of each pair but the self-loops; the clamp at 1e-12 passes no gradient below it
      const int64_t N = g.N;
      const int64_t* rp = g.rowptr.data_ptr<int64_t>();
      const int64_t* src = g.source.data_ptr<int64_t>();
      const int64_t* row = g.row.data_ptr<int64_t>();
      const float* w = g.weight.data_ptr<float>();
      const float* gl = g_lw.data_ptr<float>();
      float* ga = g_adj.data_ptr<float>();
      for (int64_t q = 0; q < g.P; ++q)
        for (int64_t k = rp[q]; k < rp[q + 1]; ++k)
          if (src[k] != q && w[k] >= 1e-12f) ga[row[q] * N + row[src[k]] % N] += gl[k] / w[k];
    }
  }
  for (auto& t : grads) t = t.contiguous();
  grads.push_back(g_adj);
  return grads;
}

// ---------------------------------------------------------------------------------------------
// CGRL's causal VGAE with a gate mask (vgae.py's CausalVGAE and EdgeGate) and, in training,
// its objective for lambda_info = 0 (objective.py: lambda_vgae * (reconstruction + KL) +
// lambda_gate * the gate's KL, or for the supervised mask lambda_supervised * the BCE of the
// ego's gates to the relevance labels), forward and backward. The random draws are made by the
// caller (the same torch calls as the pure path): noise (S, R, L) and uniforms (S, R, R) for the
// first S graphs, R >= N the rows before a crop; labels (B, N) the supervised mask's, else empty.
//
// vcfg: {latent L, causal Lc, ln_eps, gate_prior, gate_temperature, lambda_vgae, lambda_gate,
//        lambda_supervised, supervised (1 or 0)}
// params: gcn W, b, gcn_mu W, b, gcn_logvar W, b, gate target W, b, gate source W, gate out W, b
// ---------------------------------------------------------------------------------------------

namespace {

struct Vcfg {
  int64_t L, Lc;
  float eps, prior, temperature, lambda_vgae, lambda_gate, lambda_supervised;
  bool supervised;
  Vcfg(const std::vector<double>& c)
      : L(static_cast<int64_t>(c[0])), Lc(static_cast<int64_t>(c[1])), eps(c[2]), prior(c[3]), temperature(c[4]),
        lambda_vgae(c[5]), lambda_gate(c[6]), lambda_supervised(c[7]), supervised(c[8] > 0.) {}
};

float sigmoid(float x) { return 1.f / (1.f + std::exp(-x)); }

}  // namespace

// A_c (B, N, N); with objective, the objective (scalar), the logged terms (vgae, sparsity,
// spread, supervised) and the tensors vgae_backward needs (handed to it without the three outputs)
std::vector<Tensor> vgae_forward(const std::vector<double>& config, Tensor features, Tensor adjacency,
                                 const std::vector<Tensor>& p, Tensor noise, Tensor uniforms, Tensor labels,
                                 bool objective) {
  const Vcfg c(config);
  TORCH_CHECK(!objective || !c.supervised || labels.numel() == adjacency.size(0) * adjacency.size(1),
              "vgae_forward: the supervised mask's objective needs (B, N) labels");
  features = features.contiguous(), adjacency = adjacency.contiguous();
  Tensor f;
  Graphs g = prepare(features, adjacency, true, false, false, f);
  const int64_t B = g.B, N = g.N, P = g.P, L = c.L, Lc = c.Lc;
  const int64_t S = noise.numel() ? noise.size(0) : 0, R = noise.numel() ? noise.size(1) : N;
  const float* a = adjacency.data_ptr<float>();
  const int64_t* row = g.row.data_ptr<int64_t>();
  const float* m = g.mask.data_ptr<float>();
  // H0 = ReLU(Ã F W0^T + b0); O = (Ã H0 [Wmu; Wlv]^T + [bmu; blv]) * mask
  Tensor p0 = at::mm(f, p[0].t());
  Tensor h0 = propagate(g, p0, 1.f, Tensor(), 0.f).add_(p[1]).relu_();
  Tensor wcat = torch::cat({p[2], p[4]}), bcat = torch::cat({p[3], p[5]});
  Tensor p1 = at::mm(h0, wcat.t());
  Tensor o = propagate(g, p1, 1.f, Tensor(), 0.f).add_(bcat);
  apply_mask(g, o);
  // the gate: LayerNorm(z_c) (no affine) -> target / source products
  Tensor zc = o.narrow(1, 0, Lc).contiguous();
  Tensor zn = torch::empty_like(zc), zr = torch::empty({P}, zc.options());
  {
    const float* z = zc.data_ptr<float>();
    float* n = zn.data_ptr<float>();
    float* r = zr.data_ptr<float>();
    for (int64_t q = 0; q < P; ++q) r[q] = norm_row(z + q * Lc, Lc, c.eps, false, n + q * Lc);
  }
  Tensor t = linear(zn, p[6], p[7]), sg = at::mm(zn, p[8].t());
  const int64_t Hg = t.size(1);
  // the observed edges, in (b, i, j) order, between computed rows
  std::vector<int64_t> e_target, e_source;
  for (int64_t q = 0; q < P; ++q) {
    const int64_t b0 = g.start(q), n_b = g.count(q);
    for (int64_t k = 0; k < n_b; ++k)
      if (a[row[q] * N + row[b0 + k] % N] > 0.f) e_target.push_back(q), e_source.push_back(b0 + k);
  }
  const int64_t E = static_cast<int64_t>(e_target.size());
  auto longs = features.options().dtype(torch::kLong);
  Tensor edges = torch::empty({2, E}, longs);
  std::copy(e_target.begin(), e_target.end(), edges.data_ptr<int64_t>());
  std::copy(e_source.begin(), e_source.end(), edges.data_ptr<int64_t>() + E);
  Tensor prob = torch::empty({E}, features.options()), kept = torch::empty({E}, features.options());
  Tensor a_c = torch::zeros_like(adjacency);
  {
    const float* ts = t.data_ptr<float>();
    const float* ss = sg.data_ptr<float>();
    const float* wo = p[9].data_ptr<float>();
    const float bo = p[10].item<float>();
    const float* u = S ? uniforms.data_ptr<float>() : nullptr;
    float* pr = prob.data_ptr<float>();
    float* kp = kept.data_ptr<float>();
    float* ac = a_c.data_ptr<float>();
    for (int64_t e = 0; e < E; ++e) {
      const int64_t i = e_target[e], j = e_source[e];
      float logit = bo;
      for (int64_t k = 0; k < Hg; ++k) logit += wo[k] * std::max(ts[i * Hg + k] + ss[j * Hg + k], 0.f);
      pr[e] = sigmoid(logit);
      const int64_t b = row[i] / N, ii = row[i] % N, jj = row[j] % N;
      if (b < S) {  // binary-concrete sample of the uniform drawn for (b, i, j)
        const float uu = std::min(std::max(u[(b * R + ii) * R + jj], 1e-6f), 1.f - 1e-6f);
        kp[e] = sigmoid((logit + std::log(uu) - std::log1p(-uu)) / c.temperature);
      } else {
        kp[e] = pr[e];
      }
      ac[row[i] * N + jj] = kp[e] * a[row[i] * N + jj];
    }
  }
  std::vector<Tensor> out = {a_c};
  if (!objective) return out;
  // z = mu + eps exp(logvar / 2) on the sampled graphs' present rows, mu elsewhere
  Tensor z = o.narrow(1, 0, L).contiguous(), lv = o.narrow(1, L, L).clamp(-10.f, 10.f).contiguous();
  Tensor eps_rows = torch::zeros({P, L}, features.options());
  {
    const float* nz = S ? noise.data_ptr<float>() : nullptr;
    const float* lvs = lv.data_ptr<float>();
    float* zs = z.data_ptr<float>();
    float* er = eps_rows.data_ptr<float>();
    for (int64_t q = 0; q < P; ++q) {
      const int64_t b = row[q] / N, i = row[q] % N;
      if (b >= S || m[q] == 0.f) continue;
      for (int64_t k = 0; k < L; ++k) {
        er[q * L + k] = nz[(b * R + i) * L + k];
        zs[q * L + k] += er[q * L + k] * std::exp(0.5f * lvs[q * L + k]) * m[q];
      }
    }
  }
  // reconstruction: weighted BCE of sigma(z_i . z_j) to A over pairs of present vehicles
  double count = 0., positives = 0.;
  const float* zs = z.data_ptr<float>();
  for_present_pairs(g, [&](int64_t q, int64_t r) { count += 1., positives += a[row[q] * N + row[r] % N]; });
  const float pos_weight = std::max(static_cast<float>((count - positives) / std::max(positives, 1.)), 1.f);
  double bce = 0.;
  for_present_pairs(g, [&](int64_t q, int64_t r) {
    float x = 0.f;
    for (int64_t l = 0; l < L; ++l) x += zs[q * L + l] * zs[r * L + l];
    const float y = a[row[q] * N + row[r] % N];
    bce += (1.f - y) * x + (1.f + (pos_weight - 1.f) * y) * (std::log1p(std::exp(-std::abs(x))) + std::max(-x, 0.f));
  });
  const double reconstruction = bce / std::max(count, 1.);
  // KL(q(Z) || N(0, I)) per graph over its n present nodes, / n^2, mean over graphs
  double kl = 0.;
  {
    const float* ms = o.data_ptr<float>();
    const float* lvs = lv.data_ptr<float>();
    const int64_t* first = g.first.data_ptr<int64_t>();
    for (int64_t b = 0; b < B; ++b) {
      double n = 0., total = 0.;
      for (int64_t q = first[b]; q < first[b + 1]; ++q) {
        if (m[q] == 0.f) continue;
        n += 1.;
        for (int64_t l = 0; l < L; ++l) {
          const float mu = ms[q * 2 * L + l], v = lvs[q * L + l];
          total += 0.5 * (mu * mu + std::exp(v) - 1.f - v);
        }
      }
      kl += total / std::pow(std::max(n, 1.), 2);
    }
    kl /= B;
  }
  // the gate's KL(Bernoulli(p) || Bernoulli(r)) over the observed edges; sparsity and spread for the log
  double gate_kl = 0., p_sum = 0., kept_sum = 0., a_sum = 0.;
  const float* pr = prob.data_ptr<float>();
  for (int64_t e = 0; e < E; ++e) {
    const float q = std::min(std::max(pr[e], 1e-6f), 1.f - 1e-6f);
    gate_kl += q * std::log(q / c.prior) + (1.f - q) * std::log((1.f - q) / (1.f - c.prior));
    p_sum += pr[e];
  }
  const float* ac = a_c.data_ptr<float>();
  for (int64_t k = 0; k < adjacency.numel(); ++k) kept_sum += ac[k], a_sum += a[k];
  const double p_mean = p_sum / std::max<double>(E, 1.);
  double p_var = 0.;
  for (int64_t e = 0; e < E; ++e) p_var += (pr[e] - p_mean) * (pr[e] - p_mean);
  const double spread = E > 1 ? std::sqrt(p_var / (E - 1.)) : 0.;
  gate_kl /= std::max<double>(E, 1.);
  // the supervised mask: BCE of the ego's gates p_0j (clamped) to the labels, over the ego's observed edges
  double supervised = 0., ego_edges = 0.;
  if (c.supervised) {
    labels = labels.to(features.options()).contiguous();
    const float* y = labels.data_ptr<float>();
    const int64_t* et = edges.data_ptr<int64_t>();
    const int64_t* es = et + E;
    for (int64_t e = 0; e < E; ++e) {
      if (row[et[e]] % N != 0) continue;
      const float q = std::min(std::max(pr[e], 1e-6f), 1.f - 1e-6f), yy = y[(row[et[e]] / N) * N + row[es[e]] % N];
      supervised += -(yy * std::log(q) + (1.f - yy) * std::log1p(-q));
      ego_edges += 1.;
    }
    supervised /= std::max(ego_edges, 1.);
  }
  const double vgae = reconstruction + kl;
  const double regulariser = c.supervised ? c.lambda_supervised * supervised : c.lambda_gate * gate_kl;
  Tensor total = torch::full({}, static_cast<float>(c.lambda_vgae * vgae + regulariser), features.options());
  Tensor terms = torch::tensor({vgae, kept_sum / std::max(a_sum, 1.), spread, supervised}, torch::kFloat64);
  Tensor scalars = torch::tensor({pos_weight, static_cast<float>(std::max(count, 1.)), static_cast<float>(E),
                                  static_cast<float>(std::max(ego_edges, 1.))}, features.options());
  out.insert(out.end(), {total, terms, f, adjacency, g.row, g.first, g.mask, g.norm, g.inv_sqrt, h0, o, lv, z, eps_rows,
                         zn, zr, t, sg, edges, prob, kept, scalars, uniforms, c.supervised ? labels : torch::empty({0}, features.options())});
  return out;
}

// grads of every parameter (params' order) from dL/dA_c (B, N, N) and dL/dobjective
std::vector<Tensor> vgae_backward(const std::vector<double>& config, Tensor grad_ac, double grad_objective,
                                  const std::vector<Tensor>& saved, const std::vector<Tensor>& p) {
  const Vcfg c(config);
  const Tensor &f = saved[0], &adjacency = saved[1];
  Graphs g;
  g.B = adjacency.size(0), g.N = adjacency.size(1), g.P = f.size(0);
  g.row = saved[2], g.first = saved[3], g.mask = saved[4], g.norm = saved[5], g.inv_sqrt = saved[6];
  g.index();
  const Tensor &h0 = saved[7], &o = saved[8], &lv = saved[9], &z = saved[10], &eps_rows = saved[11], &zn = saved[12],
               &zr = saved[13], &t = saved[14], &sg = saved[15], &edges = saved[16], &prob = saved[17], &kept = saved[18],
               &scalars = saved[19], &uniforms = saved[20], &labels = saved[21];
  const int64_t B = g.B, N = g.N, P = g.P, L = c.L, Lc = c.Lc, Hg = t.size(1), E = prob.size(0);
  const int64_t S = uniforms.numel() ? uniforms.size(0) : 0, R = uniforms.numel() ? uniforms.size(1) : N;
  const float* a = adjacency.data_ptr<float>();
  const int64_t* row = g.row.data_ptr<int64_t>();
  const float* m = g.mask.data_ptr<float>();
  const float pos_weight = scalars[0].item<float>(), count = scalars[1].item<float>(), ego_edges = scalars[3].item<float>();
  grad_ac = grad_ac.defined() && grad_ac.numel() ? grad_ac.contiguous() : Tensor();
  const float gobj = static_cast<float>(grad_objective);
  std::vector<Tensor> grads(p.size());
  // gate: dL/dlogit per edge, from A_c and the gate's KL (or the supervised mask's BCE)
  Tensor d_t = torch::zeros_like(t), d_s = torch::zeros_like(sg);
  grads[9] = torch::zeros_like(p[9]);
  double d_bo = 0.;
  {
    const int64_t* et = edges.data_ptr<int64_t>();
    const int64_t* es = et + E;
    const float* pr = prob.data_ptr<float>();
    const float* kp = kept.data_ptr<float>();
    const float* ts = t.data_ptr<float>();
    const float* ss = sg.data_ptr<float>();
    const float* wo = p[9].data_ptr<float>();
    const float* gac = grad_ac.defined() ? grad_ac.data_ptr<float>() : nullptr;
    float* dts = d_t.data_ptr<float>();
    float* dss = d_s.data_ptr<float>();
    float* dwo = grads[9].data_ptr<float>();
    const float kl_scale = c.supervised ? 0.f : gobj * c.lambda_gate / std::max<float>(E, 1.f);
    const float bce_scale = c.supervised ? gobj * c.lambda_supervised / ego_edges : 0.f;
    const float* y = c.supervised ? labels.data_ptr<float>() : nullptr;
    for (int64_t e = 0; e < E; ++e) {
      const int64_t i = et[e], j = es[e], b = row[i] / N, jj = row[j] % N;
      const float d_kept = gac ? gac[row[i] * N + jj] * a[row[i] * N + jj] : 0.f;
      float d_logit = 0.f, d_prob = 0.f;
      if (b < S) d_logit += d_kept * kp[e] * (1.f - kp[e]) / c.temperature;
      else d_prob += d_kept;
      if (pr[e] >= 1e-6f && pr[e] <= 1.f - 1e-6f) {
        if (y == nullptr)
          d_prob += kl_scale * (std::log(pr[e] / c.prior) - std::log((1.f - pr[e]) / (1.f - c.prior)));
        else if (row[i] % N == 0)  // the ego's edge: d BCE / dp
          d_prob += bce_scale * ((1.f - y[b * N + jj]) / (1.f - pr[e]) - y[b * N + jj] / pr[e]);
      }
      d_logit += d_prob * pr[e] * (1.f - pr[e]);
      d_bo += d_logit;
      for (int64_t k = 0; k < Hg; ++k) {
        const float u = ts[i * Hg + k] + ss[j * Hg + k];
        if (u <= 0.f) continue;
        dwo[k] += d_logit * u;
        dts[i * Hg + k] += d_logit * wo[k];
        dss[j * Hg + k] += d_logit * wo[k];
      }
    }
  }
  grads[10] = torch::full({1}, static_cast<float>(d_bo), p[10].options());
  grads[6] = at::mm(d_t.t(), zn), grads[7] = d_t.sum(0), grads[8] = at::mm(d_s.t(), zn);
  Tensor d_zn = at::addmm(at::mm(d_t, p[6]), d_s, p[8]);
  // dL/dO = [dmu | dlogvar_raw]
  Tensor d_o = torch::zeros_like(o);
  {
    float* dos = d_o.data_ptr<float>();
    const float* dn = d_zn.data_ptr<float>();
    const float* n = zn.data_ptr<float>();
    const float* r = zr.data_ptr<float>();
    for (int64_t q = 0; q < P; ++q) {  // LayerNorm backward, no affine
      float m1 = 0.f, m2 = 0.f;
      for (int64_t k = 0; k < Lc; ++k) m1 += dn[q * Lc + k], m2 += dn[q * Lc + k] * n[q * Lc + k];
      m1 /= Lc, m2 /= Lc;
      for (int64_t k = 0; k < Lc; ++k) dos[q * 2 * L + k] = r[q] * (dn[q * Lc + k] - m1 - n[q * Lc + k] * m2);
    }
    // reconstruction -> dz
    std::vector<float> dz(P * L, 0.f);
    const float* zs = z.data_ptr<float>();
    const float scale = gobj * c.lambda_vgae / count;
    for_present_pairs(g, [&](int64_t q, int64_t r) {
      float x = 0.f;
      for (int64_t l = 0; l < L; ++l) x += zs[q * L + l] * zs[r * L + l];
      const float y = a[row[q] * N + row[r] % N];
      const float dx = scale * ((1.f - y) - (1.f + (pos_weight - 1.f) * y) * sigmoid(-x));
      for (int64_t l = 0; l < L; ++l) dz[q * L + l] += dx * zs[r * L + l], dz[r * L + l] += dx * zs[q * L + l];
    });
    // z = mu + eps exp(lv / 2) m; KL; the clamp of logvar
    const float* os = o.data_ptr<float>();
    const float* lvs = lv.data_ptr<float>();
    const float* er = eps_rows.data_ptr<float>();
    const int64_t* first = g.first.data_ptr<int64_t>();
    for (int64_t b = 0; b < B; ++b) {
      float n = 0.f;
      for (int64_t q = first[b]; q < first[b + 1]; ++q) n += m[q];
      const float kl_scale = gobj * c.lambda_vgae / (std::max(n, 1.f) * std::max(n, 1.f) * B);
      for (int64_t q = first[b]; q < first[b + 1]; ++q) {
        for (int64_t l = 0; l < L; ++l) {
          const float v = lvs[q * L + l], raw = os[q * 2 * L + L + l];
          float d_mu = dz[q * L + l], d_lv = dz[q * L + l] * er[q * L + l] * 0.5f * std::exp(0.5f * v) * m[q];
          d_mu += kl_scale * m[q] * os[q * 2 * L + l];
          d_lv += kl_scale * m[q] * 0.5f * (std::exp(v) - 1.f);
          dos[q * 2 * L + l] += d_mu;
          dos[q * 2 * L + L + l] = raw >= -10.f && raw <= 10.f ? d_lv : 0.f;
        }
      }
    }
  }
  apply_mask(g, d_o);
  Tensor none;
  grads[3] = d_o.narrow(1, 0, L).sum(0), grads[5] = d_o.narrow(1, L, L).sum(0);
  Tensor d_p1 = propagate_backward(g, d_o, Tensor(), 1.f, none);
  Tensor g_w = at::mm(d_p1.t(), h0);
  grads[2] = g_w.narrow(0, 0, L), grads[4] = g_w.narrow(0, L, L);
  Tensor d_h0 = at::mm(d_p1, torch::cat({p[2], p[4]}));
  relu_grad_(d_h0, h0);
  grads[1] = d_h0.sum(0);
  Tensor d_p0 = propagate_backward(g, d_h0, Tensor(), 1.f, none);
  grads[0] = at::mm(d_p0.t(), f);
  for (auto& x : grads) x = x.contiguous();
  return grads;
}

// ---------------------------------------------------------------------------------------------
// One learner update on the fused kernels, up to the optimiser (learner.py's _update_by_hand):
// the TD target from the target network(s) on s' (Averaged-DQN: the mean over the list, the
// current target first), the online network's greedy action on s' (Double DQN), the online
// forward on s, dL/dQ of the TD loss written out (the MSE, or importance-weighted under
// prioritized replay), and the backward into the parameters' gradients (CGRL: A_c's gradient and
// beta into the VGAE's backward). The same ATen ops in the same order as the Python it replaces,
// so the same bits; one call instead of ~60 ops from Python. For the baselines the target and
// online forwards on s' share one preparation of its graphs.
//
// vconfig: vgae_forward's vcfg for CGRL, empty for a baseline; noise, uniforms, labels: the
// training draws and labels of vgae_forward (empty for a baseline); weights: the importance
// weights (B,) or empty. grads, vgae_grads: the parameters' .grad, overwritten.
// Returns {TD loss (), loss (), Q(s, a) - y (B,), the VGAE's logged terms (4,) or empty}.
// ---------------------------------------------------------------------------------------------
std::vector<Tensor> dqn_update(const std::vector<double>& config, const std::vector<double>& vconfig, Tensor features,
                               Tensor adjacency, Tensor next_features, Tensor next_adjacency, Tensor actions, Tensor rewards,
                               Tensor discount, Tensor terminated, Tensor weights, const std::vector<Tensor>& online,
                               const std::vector<Tensor>& online_vgae, const std::vector<std::vector<Tensor>>& targets,
                               const std::vector<std::vector<Tensor>>& target_vgaes, Tensor noise, Tensor uniforms,
                               Tensor labels, double beta, bool double_dqn, const std::vector<Tensor>& grads,
                               const std::vector<Tensor>& vgae_grads) {
  TORCH_CHECK(!targets.empty(), "dqn_update: no target network");
  TORCH_CHECK(vconfig.empty() || target_vgaes.size() == targets.size(), "dqn_update: ", target_vgaes.size(),
              " target VGAEs for ", targets.size(), " target networks");
  const torch::NoGradGuard no_grad;  // the parameters require grad; nothing here is recorded
  const Cfg c(config);
  const bool causal = !vconfig.empty();
  const Tensor none = torch::empty({0}, features.options());
  features = features.contiguous(), adjacency = adjacency.contiguous();
  next_features = next_features.contiguous(), next_adjacency = next_adjacency.contiguous();
  Tensor f_next;
  Graphs g_next;
  if (!causal) g_next = prepare_for(c, next_features, next_adjacency, f_next);
  // Q(s', .) of one network without sampling (qnetwork.py's _kernel_q)
  auto next_q_of = [&](const std::vector<Tensor>& p, const std::vector<Tensor>& vp) {
    if (!causal) return qnet_on(c, g_next, f_next, next_features, next_adjacency, p, false)[0];
    Tensor a_c = vgae_forward(vconfig, next_features, next_adjacency, vp, none, none, none, false)[0];
    return qnet_forward(config, next_features, a_c, p, false)[0];
  };
  const std::vector<Tensor> no_vgae;
  Tensor next_q_target = next_q_of(targets[0], causal ? target_vgaes[0] : no_vgae);
  for (size_t k = 1; k < targets.size(); ++k) next_q_target = at::add(next_q_target, next_q_of(targets[k], causal ? target_vgaes[k] : no_vgae));
  if (targets.size() > 1) next_q_target = at::div(next_q_target, static_cast<int64_t>(targets.size()));
  const Tensor next_action = (double_dqn ? next_q_of(online, online_vgae) : next_q_target).argmax(1, true);
  const Tensor next_q = next_q_target.gather(1, next_action).squeeze(1);
  const Tensor td_target = at::add(rewards, at::mul(at::mul(discount, at::rsub(terminated, 1.0)), next_q));  // eq. 16
  // the online forward on s, keeping what the backward needs
  Tensor a_s = adjacency, objective, logged = none;
  std::vector<Tensor> vgae_saved;
  if (causal) {
    std::vector<Tensor> v = vgae_forward(vconfig, features, adjacency, online_vgae, noise, uniforms, labels, true);
    a_s = v[0], objective = v[1], logged = v[2];
    vgae_saved.assign(v.begin() + 3, v.end());
  }
  std::vector<Tensor> out = qnet_forward(config, features, a_s, online, true);
  const Tensor q = out[0];
  const std::vector<Tensor> saved(out.begin() + 1, out.end());
  const Tensor taken = actions.unsqueeze(1);
  const Tensor q_taken = q.gather(1, taken).squeeze(1);
  const Tensor errors = at::sub(q_taken, td_target);
  const double scale = 2.0 / static_cast<double>(errors.size(0));
  Tensor td_loss, grad_taken;
  if (weights.numel() == 0) {
    td_loss = at::mse_loss(q_taken, td_target);  // eq. 17
    grad_taken = at::mul(errors, scale);
  } else {
    td_loss = at::mean(at::mul(weights, errors.square()));
    grad_taken = at::mul(at::mul(weights, scale), errors);
  }
  const Tensor grad_q = at::zeros_like(q).scatter_(1, taken, grad_taken.unsqueeze(1));
  Tensor loss = td_loss;
  double weight = 0.0;
  if (causal) {
    loss = at::add(td_loss, at::mul(objective, beta));
    weight = static_cast<double>(static_cast<float>(beta));  // autograd hands the objective beta as a float32 scalar
  }
  std::vector<Tensor> g = qnet_backward(config, grad_q, saved, online, causal);
  TORCH_CHECK(grads.size() + 1 == g.size(), "dqn_update: ", grads.size(), " gradients for ", g.size() - 1, " parameters");
  for (size_t k = 0; k < grads.size(); ++k) grads[k].copy_(g[k]);
  if (causal) {
    std::vector<Tensor> vg = vgae_backward(vconfig, g.back(), weight, vgae_saved, online_vgae);
    TORCH_CHECK(vgae_grads.size() == vg.size(), "dqn_update: ", vgae_grads.size(), " VGAE gradients for ", vg.size(), " parameters");
    for (size_t k = 0; k < vg.size(); ++k) vgae_grads[k].copy_(vg[k]);
  }
  return {td_loss, loss, errors, logged};
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("forward", &gatv2_forward, "fused GATv2 attention, forward");
  m.def("backward", &gatv2_backward, "fused GATv2 attention, backward");
  m.def("qnet_forward", &qnet_forward, "the Q-network, forward");
  m.def("qnet_backward", &qnet_backward, "the Q-network, backward");
  m.def("vgae_forward", &vgae_forward, "CGRL's gated VGAE and its objective, forward");
  m.def("vgae_backward", &vgae_backward, "CGRL's gated VGAE and its objective, backward");
  m.def("dqn_update", &dqn_update, "one learner update on the fused kernels, up to the optimiser");
}
