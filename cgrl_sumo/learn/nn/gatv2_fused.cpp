#include <torch/extension.h>
#include <cmath>
#include <vector>

// Fused GATv2 attention over the pairs of a batch of small graphs (forward and backward).
// Pairs are sorted by target (rowptr gives each target's segment); every target has >= 1 pair.
// both: (V, 2 H C) float32 contiguous, W_l x | W_r x per row (sources | targets); att: (H, C);
// source: (E,) int64; log_weight: (E,) or empty. Row r of x_l is both + r * 2HC, of x_r both + r * 2HC + HC.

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
  std::vector<float> score;
  for (int64_t i = 0; i < V; ++i) {
    const int64_t begin = rp[i], end = rp[i + 1];
    score.resize(end - begin);
    for (int64_t h = 0; h < H; ++h) {
      const float* __restrict__ ri = xr + i * R + h * C;
      const float* __restrict__ ah = a + h * C;
      float peak = -INFINITY;
      for (int64_t e = begin; e < end; ++e) {
        const float* __restrict__ lj = xl + src[e] * R + h * C;
        float acc = 0.f;
#pragma omp simd reduction(+ : acc)
        for (int64_t c = 0; c < C; ++c) {
          const float u = ri[c] + lj[c];
          acc += ah[c] * (u > 0.f ? u : s * u);
        }
        if (weighted) acc += lw[e];
        score[e - begin] = acc;
        peak = acc > peak ? acc : peak;
      }
      float total = 0.f;
      for (int64_t e = begin; e < end; ++e) {
        const float w = std::exp(score[e - begin] - peak);
        score[e - begin] = w;
        total += w;
      }
      float* __restrict__ oi = o + (i * H + h) * C;
      for (int64_t e = begin; e < end; ++e) {
        const float w = score[e - begin] / total;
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
        float g = 0.f;
#pragma omp simd reduction(+ : g)
        for (int64_t c = 0; c < C; ++c) {
          g += gi[c] * lj[c];
          glj[c] += w * gi[c];
        }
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

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("forward", &gatv2_forward, "fused GATv2 attention, forward");
  m.def("backward", &gatv2_backward, "fused GATv2 attention, backward");
}
