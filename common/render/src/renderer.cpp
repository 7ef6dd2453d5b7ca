#define GL_GLEXT_PROTOTYPES
#include "binpick/render/renderer.hpp"

#include <GL/glcorearb.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>

#include "binpick/process/memory.hpp"

namespace binpick::render {
namespace {

constexpr double near_m = 0.02;
constexpr double far_m = 20.0;
// Undistorted render margins are rounded up to this many pixels, so that the two cameras of
// a rig (slightly different distortion) share one framebuffer size instead of reallocating.
constexpr int margin_step_px = 8;
// Samples of the multisampled passes. Their positions must be the standard 4x pattern
// ({1, 3, 5, 7} / 8 in x and in y), which the pass shifts assume: checked at start-up.
constexpr int msaa_samples = 4;

constexpr const char* glsl_version = "#version 330 core\n";

constexpr const char* vertex_shader = R"(
layout(location = 0) in vec3 position;  // mesh frame
uniform mat4 model_view;                // mesh frame to camera frame
uniform mat4 projection;
out vec3 v_position;  // camera frame
void main() {
  vec4 p = model_view * vec4(position, 1.0);
  v_position = p.xyz;
  gl_Position = projection * p;
}
)";

// Light at the camera centre (ring light on the lens); radiance 1 for a white surface
// facing it at 0.5 m, falling off as 1/r^2. Faces are flat: the normal comes from the
// screen-space derivatives of the camera-frame position, which lie in the triangle's plane,
// so meshes need no per-vertex normals and can share vertices. Compiled in three variants:
// RADIANCE (the supersampling passes), TRUTH (depth and id at pixel centres, no shading: the
// supersampled image has its own passes) or both (no supersampling: one pass does it all).
constexpr const char* fragment_shader = R"(
in vec3 v_position;
uniform float albedo;
uniform uint instance_id;
uniform float ambient;
uniform float specular;
uniform float shininess;
#ifdef RADIANCE
layout(location = 0) out float radiance;
#endif
#ifdef TRUTH
layout(location = 1) out float depth;
layout(location = 2) out uint id;
#endif
void main() {
#ifdef RADIANCE
  // Cosine between the face normal c (unnormalised; either side, for the back faces of thin
  // or open geometry) and the direction to the light at the eye, with one inverse square root.
  vec3 c = cross(dFdx(v_position), dFdy(v_position));
  float r2 = dot(v_position, v_position);
  float cos_i = abs(dot(c, v_position)) * inversesqrt(dot(c, c) * r2);
  float highlight = pow(cos_i, shininess);  // half vector = l: light at the eye
  radiance = (albedo * (ambient + (1.0 - ambient) * cos_i) + specular * highlight) * (0.25 / r2);
#endif
#ifdef TRUTH
  depth = v_position.z;
  id = instance_id;
#endif
}
)";

// Averages the 4x multisampled radiance of `layers` passes into one value a pixel; drawn as
// one triangle over the whole framebuffer, blended (added) into the sum of earlier groups.
constexpr const char* resolve_vertex_shader = R"(
void main() {
  vec2 corner = vec2((gl_VertexID & 1) * 4 - 1, (gl_VertexID & 2) * 2 - 1);
  gl_Position = vec4(corner, 0.0, 1.0);
}
)";

constexpr const char* resolve_fragment_shader = R"(
uniform sampler2DMSArray passes;
uniform int layers;
uniform float scale;
layout(location = 0) out float radiance;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  float sum = 0.0;
  for (int l = 0; l < layers; ++l) {
    for (int s = 0; s < 4; ++s) sum += texelFetch(passes, ivec3(p, l), s).r;
  }
  radiance = sum * scale;
}
)";

// Frames unused before a cached mesh's GPU buffers are freed (bounds the cache when scenes
// bring new meshes; long enough that a stereo pair or a calibration sweep keeps them).
constexpr std::uint64_t mesh_cache_frames = 64;

// Content fingerprint of a mesh: catches a mesh changed in place, or freed and replaced by
// another at the same address, between frames. Cheap next to the rendering (a hub is ~35 KB).
std::size_t mesh_hash(const sim::Mesh& m) {
  const std::hash<std::string_view> hash;
  const std::size_t hv = hash({reinterpret_cast<const char*>(m.vertices.data()),
                               m.vertices.size() * sizeof(Eigen::Vector3d)});
  const std::size_t ht = hash({reinterpret_cast<const char*>(m.triangles.data()),
                               m.triangles.size() * sizeof(Eigen::Vector3i)});
  return hv ^ (ht + 0x9e3779b97f4a7c15ULL + (hv << 6) + (hv >> 2));
}

GLuint compile(GLenum kind, const char* defines, const char* source) {
  const GLuint shader = glCreateShader(kind);
  const char* sources[3] = {glsl_version, defines, source};
  glShaderSource(shader, 3, sources, nullptr);
  glCompileShader(shader);
  GLint ok = 0;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(shader, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("renderer: shader does not compile: ") + log);
  }
  return shader;
}

GLuint link(const char* vertex_source, const char* fragment_defines, const char* fragment_source) {
  const GLuint vs = compile(GL_VERTEX_SHADER, "", vertex_source);
  const GLuint fs = compile(GL_FRAGMENT_SHADER, fragment_defines, fragment_source);
  const GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) throw std::runtime_error("renderer: shader program does not link");
  return program;
}

// A variant of the scene shader and where its uniforms are (-1 where the variant has none:
// setting those is a no-op).
struct SceneProgram {
  GLuint id = 0;
  GLint model_view = -1, projection = -1, albedo = -1, instance_id = -1;
  GLint ambient = -1, specular = -1, shininess = -1;

  explicit SceneProgram(const char* defines)
      : id(link(vertex_shader, defines, fragment_shader)),
        model_view(glGetUniformLocation(id, "model_view")),
        projection(glGetUniformLocation(id, "projection")),
        albedo(glGetUniformLocation(id, "albedo")),
        instance_id(glGetUniformLocation(id, "instance_id")),
        ambient(glGetUniformLocation(id, "ambient")),
        specular(glGetUniformLocation(id, "specular")),
        shininess(glGetUniformLocation(id, "shininess")) {}
};

// OpenCV camera (x right, y down, z forward) to clip space, pixel centres on integers;
// window y = v + 0.5 so that rows read back top row first.
Eigen::Matrix4f projection_from_k(double fx, double fy, double cx, double cy, int w, int h) {
  Eigen::Matrix4f p = Eigen::Matrix4f::Zero();
  p(0, 0) = static_cast<float>(2 * fx / w);
  p(0, 2) = static_cast<float>(2 * (cx + 0.5) / w - 1);
  p(1, 1) = static_cast<float>(2 * fy / h);
  p(1, 2) = static_cast<float>(2 * (cy + 0.5) / h - 1);
  p(2, 2) = static_cast<float>((far_m + near_m) / (far_m - near_m));
  p(2, 3) = static_cast<float>(-2 * far_m * near_m / (far_m - near_m));
  p(3, 2) = 1;
  return p;
}

// Board triangles are few and change with every pose: they are built in the camera frame in
// double precision and drawn with an identity model-view, in one draw per colour.
struct BoardDraw {
  GLint first = 0;
  GLsizei count = 0;
  float albedo = 0;
  std::uint16_t id = 0;
};

void append_triangle(std::vector<float>& out, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                     const Eigen::Vector3d& c) {
  for (const auto* p : {&a, &b, &c}) {
    for (int i = 0; i < 3; ++i) out.push_back(static_cast<float>((*p)[i]));
  }
}

void append_quad(std::vector<float>& out, const Eigen::Isometry3d& to_camera, double x0, double y0,
                 double x1, double y1) {
  const Eigen::Vector3d p00 = to_camera * Eigen::Vector3d(x0, y0, 0);
  const Eigen::Vector3d p10 = to_camera * Eigen::Vector3d(x1, y0, 0);
  const Eigen::Vector3d p01 = to_camera * Eigen::Vector3d(x0, y1, 0);
  const Eigen::Vector3d p11 = to_camera * Eigen::Vector3d(x1, y1, 0);
  // Both windings: a board is a sheet, seen from either side.
  append_triangle(out, p00, p10, p11);
  append_triangle(out, p00, p11, p01);
  append_triangle(out, p00, p11, p10);
  append_triangle(out, p00, p01, p11);
}

// Squares from -1 to the inner count (a board has one square more than inner corners a
// row), and a white frame one square wide: detectors need a light quiet zone around it.
void append_chessboard(std::vector<float>& out, std::vector<BoardDraw>& draws,
                       const Eigen::Isometry3d& to_camera, const Chessboard& b) {
  constexpr float dark = 0.05f, light = 0.9f;
  const double s = b.square_m;
  for (const int colour : {0, 1}) {
    const auto first = static_cast<GLint>(out.size() / 3);
    for (int r = -1; r < b.inner_rows; ++r) {
      for (int c = -1; c < b.inner_cols; ++c) {
        if (((r + c) % 2 != 0) == (colour == 1)) {
          append_quad(out, to_camera, c * s, r * s, (c + 1) * s, (r + 1) * s);
        }
      }
    }
    if (colour == 1) {
      const double x0 = -2 * s, x1 = -s, x2 = b.inner_cols * s, x3 = (b.inner_cols + 1) * s;
      const double y0 = -2 * s, y1 = -s, y2 = b.inner_rows * s, y3 = (b.inner_rows + 1) * s;
      append_quad(out, to_camera, x0, y0, x3, y1);
      append_quad(out, to_camera, x0, y2, x3, y3);
      append_quad(out, to_camera, x0, y1, x1, y2);
      append_quad(out, to_camera, x2, y1, x3, y2);
    }
    draws.push_back(
        {first, static_cast<GLsizei>(out.size() / 3) - first, colour == 0 ? dark : light, b.id});
  }
}

void check_arguments(const geometry::CameraModel& c, const std::vector<MeshInstance>& meshes,
                     const RenderOptions& o) {
  if (c.width <= 0 || c.height <= 0 || c.width > 8192 || c.height > 8192) {
    throw std::invalid_argument("render: camera size must be in 1..8192, got " +
                                std::to_string(c.width) + "x" + std::to_string(c.height));
  }
  if (!(c.fx > 0) || !(c.fy > 0)) throw std::invalid_argument("render: camera fx, fy must be > 0");
  if (o.supersampling != 1 &&
      (o.supersampling < 2 || o.supersampling > 8 || o.supersampling % 2 != 0)) {
    throw std::invalid_argument("render: options.supersampling must be 1, 2, 4, 6 or 8, got " +
                                std::to_string(o.supersampling));
  }
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    if (meshes[i].mesh == nullptr || meshes[i].mesh->triangles.empty()) {
      throw std::invalid_argument("render: meshes[" + std::to_string(i) + "] is empty");
    }
    if (meshes[i].id == 0) {
      throw std::invalid_argument("render: meshes[" + std::to_string(i) + "].id 0 is background");
    }
  }
}

bool has_distortion(const geometry::CameraModel& c) {
  for (const double d : c.distortion) {
    if (d != 0) return true;
  }
  return false;
}

}  // namespace

std::vector<Eigen::Vector3d> chessboard_corners(const Chessboard& board) {
  std::vector<Eigen::Vector3d> out;
  for (int r = 0; r < board.inner_rows; ++r) {
    for (int c = 0; c < board.inner_cols; ++c) {
      out.emplace_back(c * board.square_m, r * board.square_m, 0.0);
    }
  }
  return out;
}

struct Renderer::Impl {
  OSMesaContext context = nullptr;
  std::vector<unsigned char> default_buffer = std::vector<unsigned char>(std::size_t{16 * 16 * 4});
  std::unique_ptr<SceneProgram> shade, truth, shade_and_truth;
  GLuint resolve_program = 0, resolve_vao = 0;
  GLint loc_resolve_layers = -1, loc_resolve_scale = -1;
  // Single-sample targets: radiance (resolved, or rendered directly without supersampling),
  // then camera depth and instance ids at pixel centres.
  GLuint fbo = 0;
  GLuint targets[3] = {0, 0, 0};
  GLuint depth_buffer = 0;
  int fbo_w = 0, fbo_h = 0;
  // 4x multisampled radiance, one array layer a pass, so that up to `max_msaa_layers` passes are
  // resolved together; the depth buffer is shared (cleared every pass).
  static constexpr int max_msaa_layers = 4;
  GLuint msaa_radiance = 0, msaa_depth = 0;
  GLuint msaa_fbos[max_msaa_layers] = {};
  int msaa_w = 0, msaa_h = 0, msaa_layers = 0;

  // GPU copies of the meshes drawn recently, vertices shared through an index buffer, in the
  // mesh frame: uploaded once, not every frame.
  struct MeshBuffers {
    GLuint vao = 0, vbo = 0, ebo = 0;
    GLsizei index_count = 0;
    std::size_t hash = 0;
    std::uint64_t last_used = 0;
  };
  std::unordered_map<const sim::Mesh*, MeshBuffers> mesh_cache;
  std::uint64_t frame = 0;
  struct Draw {
    const MeshBuffers* buffers;
    Eigen::Matrix4f model_view;
    float albedo;
    std::uint16_t id;
  };
  std::vector<Draw> draws;

  GLuint board_vao = 0, board_vbo = 0;
  std::vector<float> board_vertices;
  std::vector<BoardDraw> board_draws;

  // The pinhole-to-distorted warps of the last few cameras: a stereo pair alternates two, and
  // building one (undistortPoints over every pixel) costs more than rendering the frame. Kept
  // in OpenCV's fixed-point form, which cv::remap would otherwise derive from float maps on
  // every call (same positions: it rounds to 1/32 pixel either way).
  struct DistortionMap {
    geometry::CameraModel camera;
    cv::Mat linear_xy, linear_weights, nearest_xy;
    int margin_x = 0, margin_y = 0;
  };
  std::vector<DistortionMap> maps;  // most recently used last

  Impl() {
    // llvmpipe's large buffers are freed and re-mapped every frame unless glibc keeps them.
    process::keep_large_allocations_warm();
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           0,
                           OSMESA_PROFILE,
                           OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           3,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           3,
                           0};
    context = OSMesaCreateContextAttribs(attribs, nullptr);
    if (context == nullptr) throw std::runtime_error("renderer: no OSMesa GL 3.3 core context");
    make_current();
    shade = std::make_unique<SceneProgram>("#define RADIANCE\n");
    truth = std::make_unique<SceneProgram>("#define TRUTH\n");
    shade_and_truth = std::make_unique<SceneProgram>("#define RADIANCE\n#define TRUTH\n");
    resolve_program = link(resolve_vertex_shader, "", resolve_fragment_shader);
    loc_resolve_layers = glGetUniformLocation(resolve_program, "layers");
    loc_resolve_scale = glGetUniformLocation(resolve_program, "scale");
    glUseProgram(resolve_program);
    glUniform1i(glGetUniformLocation(resolve_program, "passes"), 0);
    glGenVertexArrays(1, &resolve_vao);  // core profile draws need one, even without attributes
    glGenVertexArrays(1, &board_vao);
    glGenBuffers(1, &board_vbo);
    glBindVertexArray(board_vao);
    glBindBuffer(GL_ARRAY_BUFFER, board_vbo);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(0);
  }

  ~Impl() {
    // Current without throwing: a destructor must not, and deleting names is harmless if not.
    OSMesaMakeCurrent(context, default_buffer.data(), GL_UNSIGNED_BYTE, 16, 16);
    free_framebuffers();
    free_msaa();
    for (auto& [mesh, b] : mesh_cache) free_buffers(b);
    glDeleteBuffers(1, &board_vbo);
    glDeleteVertexArrays(1, &board_vao);
    glDeleteVertexArrays(1, &resolve_vao);
    for (const auto* p : {shade.get(), truth.get(), shade_and_truth.get()}) {
      if (p != nullptr) glDeleteProgram(p->id);
    }
    glDeleteProgram(resolve_program);
    OSMesaDestroyContext(context);
  }

  void free_framebuffers() {
    glDeleteFramebuffers(1, &fbo);
    glDeleteTextures(3, targets);
    glDeleteRenderbuffers(1, &depth_buffer);
    fbo = 0;
  }

  void free_msaa() {
    glDeleteFramebuffers(max_msaa_layers, msaa_fbos);
    glDeleteTextures(1, &msaa_radiance);
    glDeleteRenderbuffers(1, &msaa_depth);
    msaa_radiance = 0;
  }

  // Every call makes this context current: several renderers may live in one process.
  void make_current() {
    if (!OSMesaMakeCurrent(context, default_buffer.data(), GL_UNSIGNED_BYTE, 16, 16)) {
      throw std::runtime_error("renderer: cannot make the OSMesa context current");
    }
  }

  void ensure_framebuffer(int w, int h) {
    if (w == fbo_w && h == fbo_h) return;
    if (fbo != 0) free_framebuffers();
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glGenTextures(3, targets);
    // Radiance and depth as floats; ids as integers (never averaged or filtered).
    const GLint internal[3] = {GL_R32F, GL_R32F, GL_R16UI};
    const GLenum format[3] = {GL_RED, GL_RED, GL_RED_INTEGER};
    const GLenum type[3] = {GL_FLOAT, GL_FLOAT, GL_UNSIGNED_SHORT};
    for (int i = 0; i < 3; ++i) {
      glBindTexture(GL_TEXTURE_2D, targets[i]);
      glTexImage2D(GL_TEXTURE_2D, 0, internal[i], w, h, 0, format[i], type[i], nullptr);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
      glFramebufferTexture2D(GL_FRAMEBUFFER, static_cast<GLenum>(GL_COLOR_ATTACHMENT0 + i),
                             GL_TEXTURE_2D, targets[i], 0);
    }
    glGenRenderbuffers(1, &depth_buffer);
    glBindRenderbuffer(GL_RENDERBUFFER, depth_buffer);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, w, h);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_buffer);
    const GLenum buffers[3] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
    glDrawBuffers(3, buffers);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
      throw std::runtime_error("renderer: framebuffer incomplete (is libGL linked before OSMesa?)");
    }
    fbo_w = w;
    fbo_h = h;
  }

  void ensure_msaa(int w, int h, int layers) {
    if (w == msaa_w && h == msaa_h && layers == msaa_layers) return;
    if (msaa_radiance != 0) free_msaa();
    glGenTextures(1, &msaa_radiance);
    glBindTexture(GL_TEXTURE_2D_MULTISAMPLE_ARRAY, msaa_radiance);
    glTexImage3DMultisample(GL_TEXTURE_2D_MULTISAMPLE_ARRAY, msaa_samples, GL_R32F, w, h, layers,
                            GL_TRUE);
    glGenRenderbuffers(1, &msaa_depth);
    glBindRenderbuffer(GL_RENDERBUFFER, msaa_depth);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, msaa_samples, GL_DEPTH_COMPONENT32F, w, h);
    glGenFramebuffers(max_msaa_layers, msaa_fbos);
    for (int l = 0; l < layers; ++l) {
      glBindFramebuffer(GL_FRAMEBUFFER, msaa_fbos[l]);
      glFramebufferTextureLayer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, msaa_radiance, 0, l);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, msaa_depth);
      if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
        throw std::runtime_error("renderer: no 4x multisampled float framebuffer");
      }
    }
    check_sample_pattern();
    msaa_w = w;
    msaa_h = h;
    msaa_layers = layers;
  }

  // The pass shifts assume the standard 4x pattern (one sample on each of the rows and
  // columns {1, 3, 5, 7} / 8 of the pixel); checked on the bound multisampled framebuffer.
  static void check_sample_pattern() {
    std::array<float, 2 * msaa_samples> positions{};
    for (int i = 0; i < msaa_samples; ++i) {
      glGetMultisamplefv(GL_SAMPLE_POSITION, static_cast<GLuint>(i), &positions[2 * i]);
    }
    std::array<float, msaa_samples> xs{}, ys{};
    for (int i = 0; i < msaa_samples; ++i) {
      xs[i] = positions[2 * i];
      ys[i] = positions[2 * i + 1];
    }
    std::sort(xs.begin(), xs.end());
    std::sort(ys.begin(), ys.end());
    for (int i = 0; i < msaa_samples; ++i) {
      const float expected = (2 * i + 1) / 8.0f;
      if (std::abs(xs[i] - expected) > 1e-4f || std::abs(ys[i] - expected) > 1e-4f) {
        throw std::runtime_error("renderer: the GL's 4x sample pattern is not the standard one");
      }
    }
  }

  static void free_buffers(MeshBuffers& b) {
    glDeleteBuffers(1, &b.vbo);
    glDeleteBuffers(1, &b.ebo);
    glDeleteVertexArrays(1, &b.vao);
  }

  // The cached buffers of `mesh`, uploaded if new or changed since.
  // Hashed once a frame however many instances share the mesh.
  const MeshBuffers* mesh_buffers(const sim::Mesh& mesh, std::size_t index) {
    const auto it = mesh_cache.find(&mesh);
    if (it != mesh_cache.end() && it->second.last_used == frame) return &it->second;
    const std::size_t hash = mesh_hash(mesh);
    if (it != mesh_cache.end() && it->second.hash == hash) {
      it->second.last_used = frame;
      return &it->second;
    }
    std::vector<GLuint> indices;
    indices.reserve(3 * mesh.triangles.size());
    for (const auto& t : mesh.triangles) {
      for (int i = 0; i < 3; ++i) {
        if (t[i] < 0 || static_cast<std::size_t>(t[i]) >= mesh.vertices.size()) {
          throw std::invalid_argument("render: meshes[" + std::to_string(index) +
                                      "] has a vertex index out of range");
        }
        indices.push_back(static_cast<GLuint>(t[i]));
      }
    }
    std::vector<float> positions;
    positions.reserve(3 * mesh.vertices.size());
    for (const auto& v : mesh.vertices) {
      for (int i = 0; i < 3; ++i) positions.push_back(static_cast<float>(v[i]));
    }
    MeshBuffers& b = mesh_cache[&mesh];
    b.last_used = frame;
    if (b.vao == 0) {
      glGenVertexArrays(1, &b.vao);
      glGenBuffers(1, &b.vbo);
      glGenBuffers(1, &b.ebo);
    }
    glBindVertexArray(b.vao);
    glBindBuffer(GL_ARRAY_BUFFER, b.vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(positions.size() * sizeof(float)),
                 positions.data(), GL_STATIC_DRAW);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(0);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, b.ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(indices.size() * sizeof(GLuint)),
                 indices.data(), GL_STATIC_DRAW);
    b.index_count = static_cast<GLsizei>(indices.size());
    b.hash = hash;
    return &b;
  }

  // Model-view matrices composed in double precision, rounded to float only at the end.
  void prepare_geometry(const Eigen::Isometry3d& world_to_camera,
                        const std::vector<MeshInstance>& meshes,
                        const std::vector<Chessboard>& boards) {
    ++frame;
    draws.clear();
    for (std::size_t i = 0; i < meshes.size(); ++i) {
      const auto& m = meshes[i];
      draws.push_back({mesh_buffers(*m.mesh, i), (world_to_camera * m.pose).matrix().cast<float>(),
                       static_cast<float>(m.albedo), m.id});
    }
    // Nearest first: llvmpipe tests depth before shading, so surfaces hidden behind ones
    // already drawn (the bin floor under the parts) cost no shading.
    std::stable_sort(draws.begin(), draws.end(), [](const Draw& a, const Draw& b) {
      return a.model_view(2, 3) < b.model_view(2, 3);
    });
    for (auto it = mesh_cache.begin(); it != mesh_cache.end();) {
      if (frame - it->second.last_used > mesh_cache_frames) {
        free_buffers(it->second);
        it = mesh_cache.erase(it);
      } else {
        ++it;
      }
    }
    board_vertices.clear();
    board_draws.clear();
    for (const auto& b : boards) {
      append_chessboard(board_vertices, board_draws, world_to_camera * b.pose, b);
    }
    glBindVertexArray(board_vao);
    glBindBuffer(GL_ARRAY_BUFFER, board_vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(board_vertices.size() * sizeof(float)),
                 board_vertices.data(), GL_STREAM_DRAW);
  }

  void prepare_draw(int w, int h, const RenderOptions& options) {
    glViewport(0, 0, w, h);
    // Closed meshes never show a back face; culling them halves the triangles rasterised.
    // The image is mirrored in y (rows come out top first), so outward (counter-clockwise)
    // faces arrive clockwise.
    glCullFace(GL_BACK);
    glFrontFace(GL_CW);
    for (const auto* p : {shade.get(), shade_and_truth.get()}) {
      glUseProgram(p->id);
      glUniform1f(p->ambient, static_cast<float>(options.ambient));
      glUniform1f(p->specular, static_cast<float>(options.specular));
      glUniform1f(p->shininess, static_cast<float>(options.shininess));
    }
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
  }

  void draw(const SceneProgram& p, const Eigen::Matrix4f& projection) {
    glEnable(GL_DEPTH_TEST);
    glEnable(GL_CULL_FACE);
    glDisable(GL_BLEND);
    glUseProgram(p.id);
    glUniformMatrix4fv(p.projection, 1, GL_FALSE, projection.data());
    for (const auto& d : draws) {
      glUniformMatrix4fv(p.model_view, 1, GL_FALSE, d.model_view.data());
      glUniform1f(p.albedo, d.albedo);
      glUniform1ui(p.instance_id, d.id);
      glBindVertexArray(d.buffers->vao);
      glDrawElements(GL_TRIANGLES, d.buffers->index_count, GL_UNSIGNED_INT, nullptr);
    }
    if (board_draws.empty()) return;
    const Eigen::Matrix4f identity = Eigen::Matrix4f::Identity();
    glUniformMatrix4fv(p.model_view, 1, GL_FALSE, identity.data());
    glBindVertexArray(board_vao);
    for (const auto& d : board_draws) {
      glUniform1f(p.albedo, d.albedo);
      glUniform1ui(p.instance_id, d.id);
      glDrawArrays(GL_TRIANGLES, d.first, d.count);
    }
  }

  // One multisampled pass into array layer `layer`.
  void draw_radiance_pass(const Eigen::Matrix4f& projection, int layer) {
    glBindFramebuffer(GL_FRAMEBUFFER, msaa_fbos[layer]);
    const float zero[4] = {0, 0, 0, 0};
    glClearBufferfv(GL_COLOR, 0, zero);
    glClear(GL_DEPTH_BUFFER_BIT);
    draw(*shade, projection);
  }

  // Adds the mean of the first `layers` layers' samples, times `scale`, to the single-sample
  // radiance target (overwrites it if `first`).
  void resolve(int layers, float scale, bool first) {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    const GLenum radiance_only[1] = {GL_COLOR_ATTACHMENT0};
    glDrawBuffers(1, radiance_only);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    if (first) {
      glDisable(GL_BLEND);
    } else {
      glEnable(GL_BLEND);
      glBlendFunc(GL_ONE, GL_ONE);
    }
    glUseProgram(resolve_program);
    glUniform1i(loc_resolve_layers, layers);
    glUniform1f(loc_resolve_scale, scale);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D_MULTISAMPLE_ARRAY, msaa_radiance);
    glBindVertexArray(resolve_vao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
  }

  // The single-sample pass whose depth and ids are the truth at each pixel centre, and
  // whose radiance is the image when there is no supersampling.
  void draw_truth_pass(const Eigen::Matrix4f& projection, bool with_radiance) {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    const GLenum all[3] = {with_radiance ? GLenum{GL_COLOR_ATTACHMENT0} : GLenum{GL_NONE},
                           GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
    glDrawBuffers(3, all);
    const float zero[4] = {0, 0, 0, 0};
    const GLuint zero_id[4] = {0, 0, 0, 0};
    if (with_radiance) glClearBufferfv(GL_COLOR, 0, zero);
    glClearBufferfv(GL_COLOR, 1, zero);
    glClearBufferuiv(GL_COLOR, 2, zero_id);
    glClear(GL_DEPTH_BUFFER_BIT);
    draw(with_radiance ? *shade_and_truth : *truth, projection);
  }

  void read(GLenum attachment, GLenum format, GLenum type, cv::Mat& out) {
    glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
    glReadBuffer(attachment);
    glReadPixels(0, 0, out.cols, out.rows, format, type, out.data);
  }

  // For every pixel of the distorted image, where it is in the pinhole render, which is
  // wider by the margins (its principal point shifted by them) so that it covers every pixel
  // the distorted image sees, plus the bilinear neighbour (else corners come out black).
  const DistortionMap& distortion_map(const geometry::CameraModel& c) {
    constexpr std::size_t cached_maps = 4;
    const auto same = [&c](const DistortionMap& m) {
      const auto& o = m.camera;
      return o.width == c.width && o.height == c.height && o.fx == c.fx && o.fy == c.fy &&
             o.cx == c.cx && o.cy == c.cy && o.distortion == c.distortion;
    };
    if (const auto it = std::find_if(maps.begin(), maps.end(), same); it != maps.end()) {
      std::rotate(it, it + 1, maps.end());
      return maps.back();
    }
    if (maps.size() == cached_maps) maps.erase(maps.begin());
    std::vector<cv::Point2f> distorted;
    distorted.reserve(static_cast<std::size_t>(c.width) * c.height);
    for (int y = 0; y < c.height; ++y) {
      for (int x = 0; x < c.width; ++x) distorted.emplace_back(x, y);
    }
    const cv::Matx33d K(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(c.distortion.data()));
    std::vector<cv::Point2f> normalised;
    cv::undistortPoints(
        distorted, normalised, K, dist, cv::noArray(), cv::noArray(),
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 1e-9));
    double over_x = 0, over_y = 0;  // furthest outside the undistorted image, in pixels
    for (const auto& p : normalised) {
      const double u = c.fx * p.x + c.cx, v = c.fy * p.y + c.cy;
      over_x = std::max({over_x, -u, u - (c.width - 1)});
      over_y = std::max({over_y, -v, v - (c.height - 1)});
    }
    const auto margin = [](double over, int size) {
      const int px = static_cast<int>(std::ceil(std::min(over, static_cast<double>(size)))) + 2;
      return (px + margin_step_px - 1) / margin_step_px * margin_step_px;
    };
    const int margin_x = margin(over_x, c.width), margin_y = margin(over_y, c.height);
    cv::Mat map_x(c.height, c.width, CV_32F), map_y(c.height, c.width, CV_32F);
    for (int y = 0; y < c.height; ++y) {
      for (int x = 0; x < c.width; ++x) {
        const auto& p = normalised[static_cast<std::size_t>(y) * c.width + x];
        map_x.at<float>(y, x) = static_cast<float>(c.fx * p.x + c.cx + margin_x);
        map_y.at<float>(y, x) = static_cast<float>(c.fy * p.y + c.cy + margin_y);
      }
    }
    DistortionMap m{c, {}, {}, {}, margin_x, margin_y};
    cv::convertMaps(map_x, map_y, m.linear_xy, m.linear_weights, CV_16SC2, false);
    cv::Mat unused;
    cv::convertMaps(map_x, map_y, m.nearest_xy, unused, CV_16SC2, true);
    maps.push_back(std::move(m));
    return maps.back();
  }
};

Renderer::Renderer() : impl_(std::make_unique<Impl>()) {}
Renderer::~Renderer() = default;

RenderedView Renderer::render(const geometry::CameraModel& camera,
                              const Eigen::Isometry3d& camera_pose,
                              const std::vector<MeshInstance>& meshes,
                              const std::vector<Chessboard>& boards, const RenderOptions& options) {
  check_arguments(camera, meshes, options);
  auto& gl = *impl_;
  gl.make_current();

  const int k = options.supersampling;
  const bool distort = has_distortion(camera);
  // With distortion a wider pinhole image is rendered and warped; bilinear warping is
  // symmetric, so it blurs a little but moves no edge.
  const Impl::DistortionMap* map = distort ? &gl.distortion_map(camera) : nullptr;
  const int margin_x = map != nullptr ? map->margin_x : 0;
  const int margin_y = map != nullptr ? map->margin_y : 0;
  const int w = camera.width + 2 * margin_x;
  const int h = camera.height + 2 * margin_y;
  const double cx = camera.cx + margin_x, cy = camera.cy + margin_y;

  gl.prepare_geometry(camera_pose.inverse(), meshes, boards);
  gl.ensure_framebuffer(w, h);
  gl.prepare_draw(w, h, options);

  // k x k samples a pixel as passes of 4x MSAA, pass j shifted so that the 4 k^2 / 4
  // samples form an N-rooks pattern: every sample on its own row and column of a k^2 grid.
  // (Shifting the scene by -o moves the samples by +o.) Passes are resolved in groups of
  // up to four layers, each group adding its share of the mean.
  const int passes = k == 1 ? 0 : k * k / msaa_samples;
  if (passes > 0) {
    const int layers = std::min(passes, Impl::max_msaa_layers);
    gl.ensure_msaa(w, h, layers);
    const auto scale = static_cast<float>(1.0 / (msaa_samples * passes));
    for (int j = 0; j < passes; ++j) {
      const int jy = passes - 1 - j;  // any permutation keeps the pattern N-rooks
      const double shift_x = (j - (passes - 1) / 2.0) / (msaa_samples * passes);
      const double shift_y = (jy - (passes - 1) / 2.0) / (msaa_samples * passes);
      gl.draw_radiance_pass(
          projection_from_k(camera.fx, camera.fy, cx - shift_x, cy - shift_y, w, h), j % layers);
      if (j % layers == layers - 1 || j == passes - 1) {
        gl.resolve(j % layers + 1, scale, j < layers);
      }
    }
  }
  if (options.truth || passes == 0) {
    gl.draw_truth_pass(projection_from_k(camera.fx, camera.fy, cx, cy, w, h), passes == 0);
  }
  cv::Mat radiance(h, w, CV_32F), depth, ids;
  gl.read(GL_COLOR_ATTACHMENT0, GL_RED, GL_FLOAT, radiance);
  if (options.truth) {
    depth.create(h, w, CV_32F);
    ids.create(h, w, CV_16U);
    gl.read(GL_COLOR_ATTACHMENT1, GL_RED, GL_FLOAT, depth);
    gl.read(GL_COLOR_ATTACHMENT2, GL_RED_INTEGER, GL_UNSIGNED_SHORT, ids);
  }
  if (const GLenum e = glGetError(); e != GL_NO_ERROR) {
    throw std::runtime_error("renderer: GL error " + std::to_string(e));
  }

  RenderedView view;
  cv::Mat radiance_px;
  if (map != nullptr) {
    cv::remap(radiance, radiance_px, map->linear_xy, map->linear_weights, cv::INTER_LINEAR,
              cv::BORDER_CONSTANT);
    if (options.truth) {
      // Depth and ids of the nearest sample: never a mix of two surfaces.
      cv::remap(depth, view.depth_m, map->nearest_xy, cv::noArray(), cv::INTER_NEAREST,
                cv::BORDER_CONSTANT);
      cv::remap(ids, view.ids, map->nearest_xy, cv::noArray(), cv::INTER_NEAREST,
                cv::BORDER_CONSTANT);
    }
  } else {
    radiance_px = radiance;
    view.depth_m = depth;
    view.ids = ids;
  }
  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(radiance_px, radiance_px, cv::Size(), options.blur_sigma_px);
  }
  // Exposure and noise in one pass over the image, then rounded and saturated to 8 bits.
  const double to_grey = options.exposure * 255.0;
  if (options.noise_sigma > 0) {
    cv::Mat noise(radiance_px.size(), CV_32F);
    cv::RNG rng(options.noise_seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
    cv::scaleAdd(radiance_px, to_grey, noise, noise);
    noise.convertTo(view.grey, CV_8U);
  } else {
    radiance_px.convertTo(view.grey, CV_8U, to_grey);
  }
  return view;
}

}  // namespace binpick::render
