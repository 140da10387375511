#include "stages/eval/report_viewer.h"

#include "stages/eval/html_text.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>


namespace dage {
namespace {

// The viewer program. Kept here as one string so the report stays a single file.
const char* kViewerJs = R"JS(
(function (VIEWER_ID) {
  var data = document.getElementById(VIEWER_ID + '-data');
  var canvas = document.getElementById(VIEWER_ID);
  var meta = JSON.parse(data.getAttribute('data-meta'));
  var gl = canvas.getContext('webgl', {preserveDrawingBuffer: true, antialias: true});
  if (!gl) {
    canvas.setAttribute('data-drawn-pixels', '0');
    canvas.insertAdjacentHTML('afterend', '<p class="note">This browser has no WebGL; the 3D view is unavailable.</p>');
    return;
  }
  var bin = atob(data.textContent.trim());
  var bytes = new Uint8Array(bin.length);
  for (var i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
  var n = meta.n;
  var q = new Uint16Array(bytes.buffer, 0, 3 * n);
  var pos = new Float32Array(3 * n);
  var lo = meta.lo, hi = meta.hi;
  var c = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  var r = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2 || 1;
  for (var k = 0; k < 3 * n; ++k) {
    var a = k % 3;
    var v = lo[a] + q[k] / 65535 * (hi[a] - lo[a]) - c[a];
    pos[k] = (a === 0 ? v : -v) / r;  // OpenCV axes (y down, z ahead) to GL (y up, z back)
  }
  var col = new Uint8Array(bytes.buffer, 6 * n, 3 * n);
  function shader(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  var prog = gl.createProgram();
  gl.attachShader(prog, shader(gl.VERTEX_SHADER,
    'attribute vec3 p; attribute vec3 c; uniform mat4 m; uniform float s; varying vec3 vc;' +
    'void main() { gl_Position = m * vec4(p, 1.0); gl_PointSize = s; vc = c; }'));
  gl.attachShader(prog, shader(gl.FRAGMENT_SHADER,
    'precision mediump float; varying vec3 vc; void main() { gl_FragColor = vec4(vc, 1.0); }'));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  gl.useProgram(prog);
  function attribute(name, array, size, type, normalised) {
    var b = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, b);
    gl.bufferData(gl.ARRAY_BUFFER, array, gl.STATIC_DRAW);
    var loc = gl.getAttribLocation(prog, name);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, size, type, normalised, 0, 0);
  }
  attribute('p', pos, 3, gl.FLOAT, false);
  attribute('c', col, 3, gl.UNSIGNED_BYTE, true);
  var uM = gl.getUniformLocation(prog, 'm'), uS = gl.getUniformLocation(prog, 's');
  var view = {yaw: 0, pitch: 0, dist: 2.6};
  function mul(a, b) {  // column-major 4x4
    var o = new Float32Array(16);
    for (var i = 0; i < 4; ++i)
      for (var j = 0; j < 4; ++j) {
        var s = 0;
        for (var k = 0; k < 4; ++k) s += a[k * 4 + j] * b[i * 4 + k];
        o[i * 4 + j] = s;
      }
    return o;
  }
  function matrix() {
    var f = 1 / Math.tan(0.5 * 0.8), asp = canvas.width / canvas.height, zn = 0.01, zf = 100;
    var P = [f / asp, 0, 0, 0, 0, f, 0, 0, 0, 0, (zf + zn) / (zn - zf), -1, 0, 0, 2 * zf * zn / (zn - zf), 0];
    var cy = Math.cos(view.yaw), sy = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
    var Ry = [cy, 0, -sy, 0, 0, 1, 0, 0, sy, 0, cy, 0, 0, 0, 0, 1];
    var Rx = [1, 0, 0, 0, 0, cp, sp, 0, 0, -sp, cp, 0, 0, 0, 0, 1];
    var T = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -view.dist, 1];
    return mul(P, mul(T, mul(Rx, Ry)));
  }
  function draw() {
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.97, 0.97, 0.97, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.uniformMatrix4fv(uM, false, matrix());
    gl.uniform1f(uS, Math.max(1.5, 3.0 * canvas.width / 900));
    gl.drawArrays(gl.POINTS, 0, n);
  }
  draw();
  var px = new Uint8Array(canvas.width * canvas.height * 4);
  gl.readPixels(0, 0, canvas.width, canvas.height, gl.RGBA, gl.UNSIGNED_BYTE, px);
  var drawn = 0;
  for (var i = 0; i < px.length; i += 4)
    if (Math.abs(px[i] - 247) > 3 || Math.abs(px[i + 1] - 247) > 3 || Math.abs(px[i + 2] - 247) > 3) ++drawn;
  canvas.setAttribute('data-drawn-pixels', String(drawn));
  var drag = null;
  canvas.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY]; });
  window.addEventListener('mouseup', function () { drag = null; });
  window.addEventListener('mousemove', function (e) {
    if (!drag) return;
    view.yaw += (e.clientX - drag[0]) * 0.01;
    view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener('wheel', function (e) {
    e.preventDefault();
    view.dist = Math.max(0.3, Math.min(20, view.dist * Math.exp(e.deltaY * 0.001)));
    draw();
  }, {passive: false});
  canvas.addEventListener('dblclick', function () { view = {yaw: 0, pitch: 0, dist: 2.6}; draw(); });
}))JS";

}  // namespace

std::string CloudViewerHtml(const PointCloud& cloud, size_t max_points, const std::string& id) {
  const size_t step = std::max<size_t>(1, (cloud.size() + max_points - 1) / std::max<size_t>(1, max_points));
  std::vector<size_t> take;
  for (size_t i = 0; i < cloud.size(); i += step)
    if (cloud.points[i].allFinite()) take.push_back(i);
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
  for (size_t i : take) { lo = lo.cwiseMin(cloud.points[i]); hi = hi.cwiseMax(cloud.points[i]); }
  if (take.empty()) lo = hi = Eigen::Vector3f::Zero();
  const size_t n = take.size();
  std::vector<uint8_t> bytes(9 * n);
  for (size_t k = 0; k < n; ++k) {
    const Eigen::Vector3f& p = cloud.points[take[k]];
    for (int a = 0; a < 3; ++a) {
      const float span = hi(a) - lo(a);
      const uint16_t q = span > 0 ? uint16_t(std::lround(std::clamp((p(a) - lo(a)) / span, 0.0f, 1.0f) * 65535)) : 0;
      bytes[6 * k + 2 * a] = uint8_t(q & 255);  // little-endian, as typed arrays read it
      bytes[6 * k + 2 * a + 1] = uint8_t(q >> 8);
      bytes[6 * n + 3 * k + a] = cloud.HasColors() ? cloud.colors[take[k]][a] : 160;
    }
  }
  std::ostringstream o;
  o << "<canvas id='" << id << "' class='viewer' width='900' height='560' data-points='" << n << "'></canvas>";
  o << "<script type='application/octet-stream' id='" << id << "-data' data-meta='{\"n\":" << n << ",\"lo\":[" << lo(0) << "," << lo(1) << "," << lo(2)
    << "],\"hi\":[" << hi(0) << "," << hi(1) << "," << hi(2) << "]}'>" << Base64(bytes) << "</script>";
  o << "<script>" << kViewerJs << "('" << id << "');</script>";
  return o.str();
}

std::string ErrorHookScript() {
  return "<script>(function(){var errors=[];function note(m){errors.push(String(m));document.documentElement.setAttribute('data-js-errors',"
         "String(errors.length));var l=document.getElementById('js-errors');if(l)l.textContent=errors.join('\\n');}"
         "window.addEventListener('error',function(e){note(e.message);});var ce=console.error;console.error=function(){"
         "note(Array.prototype.join.call(arguments,' '));ce.apply(console,arguments);};"
         "document.documentElement.setAttribute('data-js-errors','0');})();</script>";
}

}  // namespace dage
