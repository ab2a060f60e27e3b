#include "io/run_file.hpp"

#include "analysis/registry.hpp"


#include <H5Cpp.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

namespace interlock::io {

std::string unitsOf(const std::string& name) {
  // The observables' columns and profiles: their registry's units.
  if (const std::optional<std::string> unit = analysis::observedUnit(name)) return *unit;
  static const std::map<std::string, std::string> units = {
      // /taps columns of the protocol
      {"relax_time", "s"}, {"relax_reached_rest", "1"}, {"relax_max_speed", "m/s"}, {"time", "s"}, {"steps", "1"},
      {"wall_seconds", "s"},
      // grains (snapshots, trajectory, last_good, checkpoint)
      {"position", "m"}, {"orientation", "1 (unit quaternion w x y z)"}, {"velocity", "m/s"},
      {"angular_velocity", "rad/s"}, {"contacts", "1"}, {"neighbours", "1"}, {"grain_id", "1"},
      {"axis_1", "1"}, {"axis_2", "1"}, {"axis_3", "1"}, {"child_position", "m"}, {"child_radius", "m"},
      {"child_grain", "1"},
      // forces
      {"normal_over_mg", "m g"}, {"histogram_edges", "m g"}, {"histogram_density", "1/(m g)"},
      // grain and container
      {"child_centers", "m"}, {"child_radii", "m"}, {"mass", "kg"}, {"inertia", "kg m^2"}, {"radius", "m"},
      {"floor_z", "m"}, {"lid_z", "m"},
      // checkpoint
      {"engine_state", "mixed SI (the engine's own state vector)"},
  };
  const auto it = units.find(name);
  if (it == units.end()) throw std::logic_error("run file: no unit for the dataset '" + name + "'");
  return it->second;
}

namespace {

// How an array of `count` values is stored: chunked whole, with HDF5's fletcher32 checksum (so
// that damage anywhere in a run file fails to read instead of reading as other numbers), and
// compressed (shuffle + deflate) from a few thousand values on.
H5::DSetCreatPropList storage(const std::vector<hsize_t>& dims, std::size_t count) {
  H5::DSetCreatPropList properties;
  const bool chunked = count > 0;
  if (chunked) properties.setChunk(static_cast<int>(dims.size()), dims.data());
  if (chunked) properties.setFletcher32();
  if (chunked && count >= 4096) {
    properties.setShuffle();
    properties.setDeflate(6);
  }
  return properties;
}

// Arrays of more than a few thousand values are stored compressed (byte shuffle + deflate,
// lossless): run files are committed to the repository and must stay small. Every array carries
// a checksum (storage).
void writeArray(H5::Group& g, const std::string& name, const std::vector<double>& data, std::vector<hsize_t> dims) {
  if (dims.empty()) dims = {data.size()};
  H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  H5::DataSet ds = g.createDataSet(name, H5::PredType::NATIVE_DOUBLE, space, storage(dims, data.size()));
  if (!data.empty()) ds.write(data.data(), H5::PredType::NATIVE_DOUBLE);
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  ds.createAttribute("units", type, H5::DataSpace(H5S_SCALAR)).write(type, unitsOf(name));
}

// While a run file is read outside its checkpoint: the datasets whose data failed to read (a
// checksum that does not verify), which then read as NaN (RunRecord::damaged). Unset, a failure
// throws (the checkpoint's own reading, which reports its damage as a whole).
thread_local std::vector<std::string>* gDamaged = nullptr;

template <class T>
void readData(const H5::Group& g, const std::string& name, H5::DataSet& ds, std::vector<T>& out, const H5::PredType& type,
              T blank) {
  if (out.empty()) return;
  try {
    ds.read(out.data(), type);
  } catch (const H5::Exception&) {
    if (!gDamaged) throw;
    gDamaged->push_back(g.getObjName() + "/" + name);
    std::fill(out.begin(), out.end(), blank);
  }
}

std::vector<double> readArray(const H5::Group& g, const std::string& name, std::vector<hsize_t>* dimsOut = nullptr) {
  H5::DataSet ds = g.openDataSet(name);
  H5::DataSpace space = ds.getSpace();
  std::vector<hsize_t> dims(static_cast<std::size_t>(space.getSimpleExtentNdims()));
  space.getSimpleExtentDims(dims.data());
  hsize_t total = 1;
  for (hsize_t d : dims) total *= d;
  std::vector<double> out(total);
  readData(g, name, ds, out, H5::PredType::NATIVE_DOUBLE, std::numeric_limits<double>::quiet_NaN());
  if (dimsOut) *dimsOut = dims;
  return out;
}

void writeString(H5::H5Object& o, const std::string& name, const std::string& value) {
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  H5::Attribute a = o.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  a.write(type, value);
}
std::string readString(const H5::H5Object& o, const std::string& name) {
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  std::string value;
  o.openAttribute(name).read(type, value);
  return value;
}
void writeNumber(H5::H5Object& o, const std::string& name, double value) {
  H5::Attribute a = o.createAttribute(name, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(H5S_SCALAR));
  a.write(H5::PredType::NATIVE_DOUBLE, &value);
}
// Integer attributes (seed, thread count, completeness) are stored as integers: a seed above
// 2^53 survives the file exactly. Reading converts, so files that stored them as float64 still read.
void writeInteger(H5::H5Object& o, const std::string& name, std::uint64_t value) {
  H5::Attribute a = o.createAttribute(name, H5::PredType::NATIVE_UINT64, H5::DataSpace(H5S_SCALAR));
  a.write(H5::PredType::NATIVE_UINT64, &value);
}
std::uint64_t readInteger(const H5::H5Object& o, const std::string& name) {
  std::uint64_t v = 0;
  o.openAttribute(name).read(H5::PredType::NATIVE_UINT64, &v);
  return v;
}
double readNumber(const H5::H5Object& o, const std::string& name) {
  double v = 0.0;
  o.openAttribute(name).read(H5::PredType::NATIVE_DOUBLE, &v);
  return v;
}

// Whole numbers per grain (ids, contact counts) as 32-bit integers, compressed like the arrays.
void writeIntArray(H5::Group& g, const std::string& name, const std::vector<int>& data) {
  const std::vector<hsize_t> dims = {data.size()};
  H5::DataSpace space(1, dims.data());
  H5::DataSet ds = g.createDataSet(name, H5::PredType::NATIVE_INT32, space, storage(dims, data.size()));
  if (!data.empty()) ds.write(data.data(), H5::PredType::NATIVE_INT32);
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  ds.createAttribute("units", type, H5::DataSpace(H5S_SCALAR)).write(type, unitsOf(name));
}

std::vector<int> readIntArray(const H5::Group& g, const std::string& name) {
  H5::DataSet ds = g.openDataSet(name);
  std::vector<int> out(static_cast<std::size_t>(ds.getSpace().getSimpleExtentNpoints()));
  readData(g, name, ds, out, H5::PredType::NATIVE_INT32, -1);
  return out;
}

std::string snapshotName(long tap) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%05ld", tap);
  return buf;
}

// Grains as flat arrays: positions N×3, orientations N×4 (w x y z), velocities, angular velocities.
void writeGrains(H5::Group& g, const std::vector<engine::GrainState>& grains) {
  std::vector<double> p, q, v, w;
  for (const auto& s : grains) {
    p.insert(p.end(), {s.position.x(), s.position.y(), s.position.z()});
    q.insert(q.end(), {s.orientation.w(), s.orientation.x(), s.orientation.y(), s.orientation.z()});
    v.insert(v.end(), {s.velocity.x(), s.velocity.y(), s.velocity.z()});
    w.insert(w.end(), {s.angularVelocity.x(), s.angularVelocity.y(), s.angularVelocity.z()});
  }
  const hsize_t n = grains.size();
  writeArray(g, "position", p, {n, 3});
  writeArray(g, "orientation", q, {n, 4});
  writeArray(g, "velocity", v, {n, 3});
  writeArray(g, "angular_velocity", w, {n, 3});
}

std::vector<engine::GrainState> readGrains(const H5::Group& g) {
  const auto p = readArray(g, "position"), q = readArray(g, "orientation"), v = readArray(g, "velocity"),
             w = readArray(g, "angular_velocity");
  std::vector<engine::GrainState> out(p.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i].position = engine::Vec3(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
    out[i].orientation = engine::Quat(q[4 * i], q[4 * i + 1], q[4 * i + 2], q[4 * i + 3]);
    out[i].velocity = engine::Vec3(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
    out[i].angularVelocity = engine::Vec3(w[3 * i], w[3 * i + 1], w[3 * i + 2]);
  }
  return out;
}

std::string baseName(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// ParaView opens FILE.xdmf (docs/output.md, "ParaView"): the container as a triangle mesh
// (static), the child spheres of every snapshot with their radius (if the file has them), and
// the grains of every snapshot as points with their data. An output named X.part is a run that
// its workflow renames to X when done (validation/Snakefile, validation/accuracy_study.py): its
// XDMF is the one of X and refers to X, so it stays valid after the rename.
void writeXdmf(const std::string& written, const RunRecord& r) {
  const std::string suffix = ".part";
  const bool part = written.size() > suffix.size() && written.compare(written.size() - suffix.size(), suffix.size(), suffix) == 0;
  const std::string path = part ? written.substr(0, written.size() - suffix.size()) : written;
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n<Domain>\n";
  auto item = [&](const std::string& group, const std::string& name, const std::string& dims, bool integer = false) {
    x << "<DataItem Dimensions=\"" << dims << "\" NumberType=\"" << (integer ? "Int\" Precision=\"4" : "Float\" Precision=\"8")
      << "\" Format=\"HDF\">" << group << "/" << name << "</DataItem>";
  };
  if (r.container) {
    // A cylinder of 48 facets up to the lid, or one grain above the highest snapshot, and the floor.
    double bounding = 0.0, top = r.container->floorZ;
    for (std::size_t c = 0; c < r.childCenters.size(); ++c)
      bounding = std::max(bounding, r.childCenters[c].norm() + r.childRadii[c]);
    for (const Snapshot& s : r.snapshots)
      for (const auto& g : s.grains) top = std::max(top, g.position.z() + 3.0 * bounding);
    if (r.container->lidZ) top = *r.container->lidZ;
    const int n = 48;
    const double rad = r.container->radius, z0 = r.container->floorZ;
    std::ostringstream points, triangles;
    points.precision(10);
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * M_PI * i / n;
      points << rad * std::cos(a) << " " << rad * std::sin(a) << " " << z0 << " " << rad * std::cos(a) << " "
             << rad * std::sin(a) << " " << top << " ";
    }
    points << "0 0 " << z0;  // the floor's centre, point 2n
    for (int i = 0; i < n; ++i) {
      const int j = (i + 1) % n;
      triangles << 2 * i << " " << 2 * j << " " << 2 * i + 1 << " " << 2 * j << " " << 2 * j + 1 << " " << 2 * i + 1 << " "
                << 2 * n << " " << 2 * j << " " << 2 * i << " ";
    }
    x << "<Grid Name=\"container\" GridType=\"Uniform\">\n<Topology TopologyType=\"Triangle\" NumberOfElements=\"" << 3 * n
      << "\"><DataItem Dimensions=\"" << 3 * n << " 3\" NumberType=\"Int\" Format=\"XML\">" << triangles.str()
      << "</DataItem></Topology>\n<Geometry GeometryType=\"XYZ\"><DataItem Dimensions=\"" << 2 * n + 1
      << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">" << points.str() << "</DataItem></Geometry>\n</Grid>\n";
  }
  if (r.childSpheres) {
    const std::size_t k = r.childCenters.size();
    x << "<Grid Name=\"child spheres\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (const Snapshot& s : r.snapshots) {
      const std::string points = std::to_string(s.grains.size() * k);
      const std::string group = baseName(path) + ":/snapshots/" + snapshotName(s.tap);
      x << "<Grid Name=\"children, tap " << s.tap << "\" GridType=\"Uniform\">\n<Time Value=\"" << s.tap << "\"/>\n"
        << "<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << points << "\"/>\n<Geometry GeometryType=\"XYZ\">";
      item(group, "child_position", points + " 3");
      x << "</Geometry>\n<Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\">";
      item(group, "child_radius", points);
      x << "</Attribute>\n<Attribute Name=\"grain\" AttributeType=\"Scalar\" Center=\"Node\">";
      item(group, "child_grain", points);
      x << "</Attribute>\n</Grid>\n";
    }
    x << "</Grid>\n";
  }
  x << "<Grid Name=\"grains\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const Snapshot& s : r.snapshots) {
    const std::string n = std::to_string(s.grains.size());
    const std::string group = baseName(path) + ":/snapshots/" + snapshotName(s.tap);
    x << "<Grid Name=\"grains, tap " << s.tap << "\" GridType=\"Uniform\">\n<Time Value=\"" << s.tap << "\"/>\n"
      << "<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n << "\" NodesPerElement=\"1\">";
    item(group, "grain_id", n + " 1", true);
    x << "</Topology>\n<Geometry GeometryType=\"XYZ\">";
    item(group, "position", n + " 3");
    x << "</Geometry>\n";
    auto attribute = [&](const std::string& name, const std::string& type, const std::string& dims, bool integer = false) {
      x << "<Attribute Name=\"" << name << "\" AttributeType=\"" << type << "\" Center=\"Node\">";
      item(group, name, dims, integer);
      x << "</Attribute>\n";
    };
    attribute("grain_id", "Scalar", n, true);
    attribute("velocity", "Vector", n + " 3");
    attribute("angular_velocity", "Vector", n + " 3");
    attribute("orientation", "Matrix", n + " 4");
    if (!s.contacts.empty()) {
      attribute("contacts", "Scalar", n, true);
      attribute("neighbours", "Scalar", n, true);
    }
    if (r.childSpheres)
      for (const char* axis : {"axis_1", "axis_2", "axis_3"}) attribute(axis, "Vector", n + " 3");
    x << "</Grid>\n";
  }
  x << "</Grid>\n</Domain>\n</Xdmf>\n";
  const std::string xdmf = path.substr(0, path.find_last_of('.')) + ".xdmf";
  const std::string tmp = xdmf + ".tmp";
  std::ofstream file(tmp);
  file << x.str();
  file.close();
  if (!file || std::rename(tmp.c_str(), xdmf.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw WriteError("cannot write " + xdmf + " (disk full?); the run file " + written + " itself is complete");
  }
}

}  // namespace

void RunRecord::addTap(const std::map<std::string, double>& values,
                       const std::map<std::string, std::vector<double>>& rowProfiles) {
  const std::size_t before = tapCount();
  for (const auto& [name, row] : rowProfiles) profiles[name].resize(before);
  for (auto& [name, rows] : profiles) {
    rows.resize(before);
    const auto it = rowProfiles.find(name);
    rows.push_back(it == rowProfiles.end() ? std::vector<double>{} : it->second);
  }
  for (const auto& [name, value] : values) {
    if (!taps.count(name)) {
      tapNames.push_back(name);
      taps[name] = std::vector<double>(before, std::numeric_limits<double>::quiet_NaN());
    }
    taps[name].push_back(value);
  }
  for (auto& [name, column] : taps) column.resize(before + 1, std::numeric_limits<double>::quiet_NaN());
}

std::size_t RunRecord::tapCount() const { return taps.empty() ? 0 : taps.begin()->second.size(); }

namespace {

// fsync a file or directory; false on failure.
bool syncPath(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags);
  if (fd < 0) return false;
  const bool ok = ::fsync(fd) == 0;
  return ::close(fd) == 0 && ok;
}

// The whole file, built in memory (HDF5's core driver, no backing store): HDF5 never touches
// the disk, so a full disk meets only the plain write below, whose every error is checked.
std::vector<char> runFileImage(const RunRecord& r);

// Write `image` to `path` (created or truncated) and fsync it; false with errno on failure.
bool writeImage(const std::string& path, const std::vector<char>& image) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return false;
  std::size_t done = 0;
  while (done < image.size()) {
    const ssize_t n = ::write(fd, image.data() + done, image.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int saved = n == 0 ? ENOSPC : errno;
      ::close(fd);
      errno = saved;
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const int saved = errno;
    ::close(fd);
    errno = saved;
    return false;
  }
  return ::close(fd) == 0;
}

}  // namespace

void writeRun(const std::string& path, const RunRecord& r) {
  H5::Exception::dontPrint();
  const std::string tmp = path + ".tmp";
  std::error_code ec;
  const bool previous = std::filesystem::exists(path, ec);
  auto fail = [&](const std::string& why) {
    std::remove(tmp.c_str());
    throw WriteError("cannot write " + path + " (" + why + "); " +
                     (previous ? "the previous " + path + " is left as it was" : std::string("no file was written")));
  };
  std::vector<char> image;
  try {
    image = runFileImage(r);
  } catch (const H5::Exception& e) {
    fail(e.getFuncName() + ": " + e.getDetailMsg());
  }
  if (!writeImage(tmp, image)) fail(tmp + ": " + std::strerror(errno));
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail(std::string("rename: ") + std::strerror(errno));
  const auto slash = path.find_last_of('/');
  syncPath(slash == std::string::npos ? "." : path.substr(0, slash + 1), O_RDONLY | O_DIRECTORY);
  writeXdmf(path, r);
}

namespace {

std::vector<char> runFileImage(const RunRecord& r) {
  H5::FileAccPropList access;
  access.setCore(1 << 20, false);
  std::vector<char> image;
  {
    H5::H5File file("interlock-run-image", H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, access);
    H5::Group root = file.openGroup("/");
    writeString(root, "scene", r.sceneText);
    writeString(root, "scene_file", r.sceneFile);
    writeString(root, "overrides", r.overrides);
    writeString(root, "engine", r.engine);
    writeString(root, "version", r.version);
    writeString(root, "effects", r.effects);
    if (!r.startedFrom.empty()) writeString(root, "started_from", r.startedFrom);
    if (!r.resumes.empty()) writeString(root, "resumes", r.resumes);
    writeInteger(root, "seed", r.seed);
    writeNumber(root, "dt", r.dt);
    writeInteger(root, "threads", static_cast<std::uint64_t>(r.threads));
    writeInteger(root, "complete", r.complete ? 1 : 0);

    H5::Group grain = file.createGroup("/grain");
    std::vector<double> centers;
    for (const auto& c : r.childCenters) centers.insert(centers.end(), {c.x(), c.y(), c.z()});
    writeArray(grain, "child_centers", centers, {r.childCenters.size(), 3});
    writeArray(grain, "child_radii", r.childRadii, {});
    writeArray(grain, "mass", {r.mass}, {1});
    std::vector<double> inertia(r.inertia.data(), r.inertia.data() + 9);
    writeArray(grain, "inertia", inertia, {3, 3});
    writeNumber(grain, "sphericity", r.sphericity);
    writeNumber(grain, "diameter", r.diameter);

    if (r.container) {
      H5::Group c = file.createGroup("/container");
      writeArray(c, "radius", {r.container->radius}, {1});
      writeArray(c, "floor_z", {r.container->floorZ}, {1});
      if (r.container->lidZ) writeArray(c, "lid_z", {*r.container->lidZ}, {1});
    }

    H5::Group taps = file.createGroup("/taps");
    for (const std::string& name : r.tapNames) writeArray(taps, name, r.taps.at(name), {});

    if (!r.profiles.empty()) {
      H5::Group profiles = file.createGroup("/profiles");
      for (const auto& [name, rows] : r.profiles) {
        std::size_t width = 1;
        for (const auto& row : rows) width = std::max(width, row.size());
        std::vector<double> padded(rows.size() * width, std::numeric_limits<double>::quiet_NaN());
        for (std::size_t i = 0; i < rows.size(); ++i) std::copy(rows[i].begin(), rows[i].end(), padded.begin() + static_cast<long>(i * width));
        writeArray(profiles, name, padded, {rows.size(), width});
      }
    }
    H5::Group snapshots = file.createGroup("/snapshots");
    H5::Group forces = file.createGroup("/forces");
    const std::size_t k = r.childCenters.size();
    for (const Snapshot& s : r.snapshots) {
      H5::Group g = snapshots.createGroup(snapshotName(s.tap));
      writeGrains(g, s.grains);
      std::vector<int> ids(s.grains.size());
      for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<int>(i);
      writeIntArray(g, "grain_id", ids);
      if (!s.contacts.empty()) {
        writeIntArray(g, "contacts", s.contacts);
        writeIntArray(g, "neighbours", s.neighbours);
      }
      if (r.childSpheres) {
        // The view the runner computed: child sphere centres, radii and grains, and the axes.
        if (s.childPositions.size() != s.grains.size() * k || s.axes[0].size() != s.grains.size())
          throw std::logic_error("io: snapshot " + std::to_string(s.tap) + " has no child-sphere view to write");
        std::vector<double> cp, cr, cg;
        for (std::size_t i = 0; i < s.childPositions.size(); ++i) {
          const engine::Vec3& p = s.childPositions[i];
          cp.insert(cp.end(), {p.x(), p.y(), p.z()});
          cr.push_back(r.childRadii[i % k]);
          cg.push_back(static_cast<double>(i / k));
        }
        writeArray(g, "child_position", cp, {s.grains.size() * k, 3});
        writeArray(g, "child_radius", cr, {});
        writeArray(g, "child_grain", cg, {});
        for (int axis = 0; axis < 3; ++axis) {
          std::vector<double> a;
          for (const engine::Vec3& column : s.axes[static_cast<std::size_t>(axis)])
            a.insert(a.end(), {column.x(), column.y(), column.z()});
          writeArray(g, "axis_" + std::to_string(axis + 1), a, {s.grains.size(), 3});
        }
      }
      if (s.forcesObserved) {
        H5::Group f = forces.createGroup(snapshotName(s.tap));
        writeArray(f, "normal_over_mg", s.normalForcesOverWeight, {});
        writeArray(f, "histogram_edges", s.histogramEdges, {});
        writeArray(f, "histogram_density", s.histogramDensity, {});
      }
    }

    if (!r.trajectory.time.empty()) {
      H5::Group t = file.createGroup("/trajectory");
      writeArray(t, "time", r.trajectory.time, {});
      std::vector<double> p, q, v, w;
      for (const auto& sample : r.trajectory.samples)
        for (const auto& s : sample) {
          p.insert(p.end(), {s.position.x(), s.position.y(), s.position.z()});
          q.insert(q.end(), {s.orientation.w(), s.orientation.x(), s.orientation.y(), s.orientation.z()});
          v.insert(v.end(), {s.velocity.x(), s.velocity.y(), s.velocity.z()});
          w.insert(w.end(), {s.angularVelocity.x(), s.angularVelocity.y(), s.angularVelocity.z()});
        }
      const hsize_t samples = r.trajectory.samples.size();
      const hsize_t n = samples ? r.trajectory.samples.front().size() : 0;
      writeArray(t, "position", p, {samples, n, 3});
      writeArray(t, "orientation", q, {samples, n, 4});
      writeArray(t, "velocity", v, {samples, n, 3});
      writeArray(t, "angular_velocity", w, {samples, n, 3});
    }

    if (r.lastGood) {
      H5::Group g = file.createGroup("/last_good");
      writeGrains(g, r.lastGood->grains);
      writeNumber(g, "time", r.lastGoodTime);
      writeString(root, "failure", r.failure);
    }

    if (r.checkpoint) {
      H5::Group c = file.createGroup("/checkpoint");
      writeArray(c, "engine_state", r.checkpoint->engineState, {});
      writeInteger(c, "taps_done", static_cast<std::uint64_t>(r.checkpoint->tapsDone));
      writeInteger(c, "steps", static_cast<std::uint64_t>(r.checkpoint->steps));
      if (r.checkpoint->inFill) {
        writeNumber(c, "fill_relax_start", r.checkpoint->relaxStart);
        writeNumber(c, "fill_rest_since", r.checkpoint->restSince);
        writeNumber(c, "fill_wall_seconds", r.checkpoint->wallSeconds);
        writeNumber(c, "fill_max_speed", r.checkpoint->maxSpeed);
      }
      H5::Group last = c.createGroup("last_rest");
      writeGrains(last, r.checkpoint->lastRest);
    }
    file.flush(H5F_SCOPE_GLOBAL);
    const ssize_t size = H5Fget_file_image(file.getId(), nullptr, 0);
    if (size < 0) throw H5::FileIException("H5Fget_file_image", "cannot size the file image");
    image.resize(static_cast<std::size_t>(size));
    if (H5Fget_file_image(file.getId(), image.data(), image.size()) != size)
      throw H5::FileIException("H5Fget_file_image", "cannot copy the file image");
    file.close();
  }
  return image;
}

}  // namespace

namespace {
// Why a file cannot be read as a run: what is (or is not) at the path.
std::string unreadable(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) return "no such file";
  if (fs::is_directory(status)) return "is a directory, not a run file";
  if (!fs::is_regular_file(status)) return "is not a regular file";
  if (fs::file_size(path, ec) == 0) return "is empty, not a run file";
  char signature[8] = {};
  std::ifstream in(path, std::ios::binary);
  in.read(signature, sizeof signature);
  if (!in || std::string(signature, 8) != std::string("\x89HDF\r\n\x1a\n", 8)) return "is not an HDF5 file, so not a run file";
  return "is an HDF5 file that does not read as an interlock run file: truncated, damaged or another program's";
}
}  // namespace

bool isRunFile(const std::string& path) {
  H5::Exception::dontPrint();
  try {
    H5::H5File file(path, H5F_ACC_RDONLY);
    H5::Group root = file.openGroup("/");
    return root.attrExists("scene") && root.attrExists("engine") && root.attrExists("version");
  } catch (const H5::Exception&) {
    return false;
  }
}

RunRecord readRun(const std::string& path) {
  H5::Exception::dontPrint();
  RunRecord r;
  struct Sink {  // damaged datasets outside the checkpoint go to r.damaged, whatever is thrown
    explicit Sink(std::vector<std::string>* to) { gDamaged = to; }
    ~Sink() { gDamaged = nullptr; }
  } sink(&r.damaged);
  try {
    H5::H5File file(path, H5F_ACC_RDONLY);
    H5::Group root = file.openGroup("/");
    r.sceneText = readString(root, "scene");
    r.sceneFile = readString(root, "scene_file");
    if (root.attrExists("overrides")) r.overrides = readString(root, "overrides");
    r.engine = readString(root, "engine");
    r.version = readString(root, "version");
    r.effects = readString(root, "effects");
    r.seed = readInteger(root, "seed");
    r.dt = readNumber(root, "dt");
    r.threads = static_cast<long>(readInteger(root, "threads"));
    r.complete = readInteger(root, "complete") != 0;
    if (root.attrExists("failure")) r.failure = readString(root, "failure");
    if (root.attrExists("started_from")) r.startedFrom = readString(root, "started_from");
    if (root.attrExists("resumes")) r.resumes = readString(root, "resumes");
    H5::Group grain = file.openGroup("/grain");
    const auto centers = readArray(grain, "child_centers");
    for (std::size_t i = 0; i + 2 < centers.size(); i += 3) r.childCenters.emplace_back(centers[i], centers[i + 1], centers[i + 2]);
    r.childRadii = readArray(grain, "child_radii");
    r.mass = readArray(grain, "mass").at(0);
    const auto inertia = readArray(grain, "inertia");
    r.inertia = Eigen::Map<const Eigen::Matrix3d>(inertia.data());
    r.sphericity = readNumber(grain, "sphericity");
    r.diameter = readNumber(grain, "diameter");
    if (file.nameExists("/container")) {
      H5::Group c = file.openGroup("/container");
      engine::ContainerSpec spec;
      spec.radius = readArray(c, "radius").at(0);
      spec.floorZ = readArray(c, "floor_z").at(0);
      if (c.nameExists("lid_z")) spec.lidZ = readArray(c, "lid_z").at(0);
      r.container = spec;
    }
    H5::Group taps = file.openGroup("/taps");
    for (hsize_t i = 0; i < taps.getNumObjs(); ++i) {
      const std::string name = taps.getObjnameByIdx(i);
      r.tapNames.push_back(name);
      r.taps[name] = readArray(taps, name);
    }
    if (file.nameExists("/profiles")) {
      H5::Group profiles = file.openGroup("/profiles");
      for (hsize_t i = 0; i < profiles.getNumObjs(); ++i) {
        const std::string name = profiles.getObjnameByIdx(i);
        std::vector<hsize_t> dims;
        const std::vector<double> padded = readArray(profiles, name, &dims);
        if (dims.size() != 2) throw std::runtime_error(path + ": /profiles/" + name + " is not a table of rows");
        std::vector<std::vector<double>>& rows = r.profiles[name];
        for (hsize_t row = 0; row < dims[0]; ++row) {
          const auto begin = padded.begin() + static_cast<long>(row * dims[1]);
          auto end = begin + static_cast<long>(dims[1]);
          while (end != begin && std::isnan(*(end - 1))) --end;  // the padding
          rows.emplace_back(begin, end);
        }
      }
    }
    H5::Group snapshots = file.openGroup("/snapshots");
    for (hsize_t i = 0; i < snapshots.getNumObjs(); ++i) {
      const std::string name = snapshots.getObjnameByIdx(i);
      Snapshot s;
      s.tap = std::stol(name);
      const H5::Group group = snapshots.openGroup(name);
      s.grains = readGrains(group);
      if (group.nameExists("contacts")) {
        s.contacts = readIntArray(group, "contacts");
        s.neighbours = readIntArray(group, "neighbours");
      }
      if (group.nameExists("child_position") && group.nameExists("axis_3")) {
        auto vectors = [](const std::vector<double>& flat) {
          std::vector<engine::Vec3> out(flat.size() / 3);
          for (std::size_t j = 0; j < out.size(); ++j) out[j] = engine::Vec3(flat[3 * j], flat[3 * j + 1], flat[3 * j + 2]);
          return out;
        };
        s.childPositions = vectors(readArray(group, "child_position"));
        for (int axis = 0; axis < 3; ++axis)
          s.axes[static_cast<std::size_t>(axis)] = vectors(readArray(group, "axis_" + std::to_string(axis + 1)));
      }
      const std::string forces = "/forces/" + name;
      if (file.nameExists(forces)) {
        s.forcesObserved = true;
        const H5::Group f = file.openGroup(forces);
        s.normalForcesOverWeight = readArray(f, "normal_over_mg");
        if (f.nameExists("histogram_edges")) {
          s.histogramEdges = readArray(f, "histogram_edges");
          s.histogramDensity = readArray(f, "histogram_density");
        }
      }
      r.snapshots.push_back(s);
    }
    if (file.nameExists("/trajectory")) {
      H5::Group t = file.openGroup("/trajectory");
      r.trajectory.time = readArray(t, "time");
      std::vector<hsize_t> dims;
      const auto p = readArray(t, "position", &dims), q = readArray(t, "orientation"), v = readArray(t, "velocity"),
                 w = readArray(t, "angular_velocity");
      const std::size_t n = dims.size() == 3 ? dims[1] : 0;
      for (std::size_t s = 0; s < r.trajectory.time.size(); ++s) {
        std::vector<engine::GrainState> sample(n);
        for (std::size_t i = 0; i < n; ++i) {
          const std::size_t a = s * n + i;
          sample[i].position = engine::Vec3(p[3 * a], p[3 * a + 1], p[3 * a + 2]);
          sample[i].orientation = engine::Quat(q[4 * a], q[4 * a + 1], q[4 * a + 2], q[4 * a + 3]);
          sample[i].velocity = engine::Vec3(v[3 * a], v[3 * a + 1], v[3 * a + 2]);
          sample[i].angularVelocity = engine::Vec3(w[3 * a], w[3 * a + 1], w[3 * a + 2]);
        }
        r.trajectory.samples.push_back(sample);
      }
    }
    if (file.nameExists("/last_good")) {
      H5::Group g = file.openGroup("/last_good");
      Snapshot last;
      last.tap = -1;
      last.grains = readGrains(g);
      r.lastGood = last;
      r.lastGoodTime = readNumber(g, "time");
    }
    if (file.nameExists("/checkpoint")) {
      H5::Group c = file.openGroup("/checkpoint");
      Checkpoint cp;
      gDamaged = nullptr;  // the checkpoint's damage is reported as a whole (checkpointDamage)
      try {
        cp.engineState = readArray(c, "engine_state");
        cp.lastRest = readGrains(c.openGroup("last_rest"));
      } catch (const H5::Exception& e) {
        r.checkpointDamage = "the checkpoint in " + path + " is damaged (its checksum or structure does not verify: " +
                             e.getFuncName() + ": " + e.getDetailMsg() + ")";
        return r;
      }
      cp.tapsDone = static_cast<long>(readNumber(c, "taps_done"));
      cp.steps = static_cast<long>(readNumber(c, "steps"));
      cp.inFill = c.attrExists("fill_relax_start");
      if (cp.inFill) {
        cp.relaxStart = readNumber(c, "fill_relax_start");
        cp.restSince = readNumber(c, "fill_rest_since");
        cp.wallSeconds = readNumber(c, "fill_wall_seconds");
        cp.maxSpeed = readNumber(c, "fill_max_speed");
      }
      r.checkpoint = cp;
    }
  } catch (const H5::Exception& e) {
    throw std::runtime_error(path + ": " + unreadable(path) + " (" + e.getDetailMsg() + ")");
  }
  return r;
}

}  // namespace interlock::io
