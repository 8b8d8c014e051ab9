#include "modex/learn/internal_model.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "modex/core/error.h"

namespace fs = std::filesystem;

namespace modex::learn {

ModelKind parseModelKind(const std::string& name) {
  if (name == "forward") return ModelKind::kForward;
  if (name == "inverse") return ModelKind::kInverse;
  throw Error("unknown model kind '" + name + "' (expected forward or inverse)");
}

std::string modelKindName(ModelKind kind) { return kind == ModelKind::kForward ? "forward" : "inverse"; }

MlpImpl::MlpImpl(int inputs, const std::vector<int>& hidden, int outputs) {
  int width = inputs;
  for (int h : hidden) {
    layers->push_back(torch::nn::Linear(width, h));
    width = h;
  }
  layers->push_back(torch::nn::Linear(width, outputs));
  register_module("layers", layers);
}

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  const size_t n = layers->size();
  for (size_t i = 0; i < n; ++i) {
    x = layers[i]->as<torch::nn::Linear>()->forward(x);
    if (i + 1 < n) x = torch::relu(x);
  }
  return x;
}

// ------------------------------------------------------------------ model info
nlohmann::json ModelInfo::toJson() const {
  return {{"kind", modelKindName(kind)},  {"hand", hand},           {"setting", settingName(setting)},
          {"state_dim", state_dim},       {"action_dim", action_dim}, {"hidden", hidden},
          {"state_mean", state_mean},     {"state_std", state_std}, {"sigma", sigma},
          {"training", training},         {"provenance", provenance}};
}

ModelInfo ModelInfo::fromJson(const nlohmann::json& j, const std::string& where) {
  ModelInfo m;
  try {
    m.kind = parseModelKind(j.at("kind").get<std::string>());
    m.hand = j.at("hand").get<std::string>();
    m.setting = parseSetting(j.at("setting").get<std::string>());
    m.state_dim = j.at("state_dim").get<int>();
    m.action_dim = j.at("action_dim").get<int>();
    m.hidden = j.at("hidden").get<std::vector<int>>();
    m.state_mean = j.at("state_mean").get<std::vector<float>>();
    m.state_std = j.at("state_std").get<std::vector<float>>();
    m.sigma = j.at("sigma").get<std::vector<float>>();
    m.training = j.value("training", nlohmann::json::object());
    m.provenance = j.value("provenance", nlohmann::json::object());
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": model header is incomplete (" + e.what() + ")");
  }
  if (m.state_dim <= 0 || m.action_dim <= 0 || static_cast<int>(m.state_mean.size()) != m.state_dim ||
      static_cast<int>(m.state_std.size()) != m.state_dim) {
    throw Error(where + ": model header has inconsistent dims");
  }
  if (m.kind == ModelKind::kInverse && static_cast<int>(m.sigma.size()) != m.action_dim) {
    throw Error(where + ": inverse model without one sigma per action");
  }
  return m;
}

// ------------------------------------------------------------------ the model
InternalModel::InternalModel(ModelInfo info, Mlp net) : info_(std::move(info)), net_(std::move(net)) {
  mean_ = torch::tensor(info_.state_mean);
  std_ = torch::tensor(info_.state_std);
  net_->eval();
}

torch::Tensor InternalModel::predictNextNormalised(const torch::Tensor& states_n, const torch::Tensor& actions) {
  return net_->forward(torch::cat({states_n, actions}, 1));
}

torch::Tensor InternalModel::predictNext(const torch::Tensor& states, const torch::Tensor& actions) {
  return denormalise(predictNextNormalised(normalise(states), actions));
}

torch::Tensor InternalModel::predictAction(const torch::Tensor& states, const torch::Tensor& targets) {
  return net_->forward(torch::cat({normalise(states), normalise(targets)}, 1)).clamp(-1.0, 1.0);
}

namespace {
std::string handModelDigest(const std::string& mjcf_path);  // below, beside the file format's CRC
}

void InternalModel::checkFor(const HandDescription& hand, ModelKind kind, const std::string& where) const {
  if (info_.kind != kind) {
    throw Error(where + " is a " + modelKindName(info_.kind) + " model; a " + modelKindName(kind) + " model is needed");
  }
  if (info_.hand != hand.name) throw Error(where + " is a model of hand '" + info_.hand + "', not '" + hand.name + "'");
  if (info_.state_dim != hand.state_dim || info_.action_dim != hand.action_dim) {
    throw Error(where + " has dims state " + std::to_string(info_.state_dim) + " / action " +
                std::to_string(info_.action_dim) + "; hand '" + hand.name + "' has " + std::to_string(hand.state_dim) +
                " / " + std::to_string(hand.action_dim));
  }
  // a model of an older version of the hand's MJCF predicts another hand: refuse it
  if (info_.provenance.is_object() && info_.provenance.contains("hand_model_crc32") && !hand.mjcf_path.empty()) {
    const std::string now = handModelDigest(hand.mjcf_path);
    if (!now.empty() && now != info_.provenance["hand_model_crc32"].get<std::string>()) {
      throw Error(where + " was trained on another version of the hand model " + hand.mjcf_path +
                  " (it has changed since, crc32 " + info_.provenance["hand_model_crc32"].get<std::string>() +
                  " then, " + now + " now): train it again");
    }
  }
}

// ------------------------------------------------------------------ files
namespace {

constexpr char kMagic[8] = {'M', 'O', 'D', 'E', 'X', 'M', 'D', 'L'};

std::uint32_t crc32(const std::string& data) {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : data) c = table[(c ^ b) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

template <typename T>
void put(std::string* out, T v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

template <typename T>
T get(const std::string& in, size_t* pos) {
  T v;
  std::memcpy(&v, in.data() + *pos, sizeof(T));
  *pos += sizeof(T);
  return v;
}

}  // namespace

void writeContainer(const std::string& path, const nlohmann::json& header, const std::string& blob) {
  const std::string json = header.dump();
  std::string out(kMagic, sizeof(kMagic));
  put<std::uint32_t>(&out, kModelFormatVersion);
  put<std::uint64_t>(&out, json.size());
  out += json;
  put<std::uint64_t>(&out, blob.size());
  out += blob;
  put<std::uint32_t>(&out, crc32(out));

  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  if (!fs::is_directory(dir)) throw Error("cannot write " + path + ": folder " + dir.string() + " does not exist");
  const std::string tmp = (dir / ("." + target.filename().string() + ".tmp." + std::to_string(::getpid()))).string();
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) throw Error("cannot write " + path + ": " + std::strerror(errno));
  size_t written = 0;
  while (written < out.size()) {
    const ssize_t n = ::write(fd, out.data() + written, out.size() - written);
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw Error("cannot write " + path + ": " + why);
    }
    written += static_cast<size_t>(n);
  }
  ::fsync(fd);
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw Error("cannot move the new file into place at " + path + ": " + why);
  }
}

void readContainer(const std::string& path, nlohmann::json* header, std::string* blob) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read model file " + path + " (missing or unreadable)");
  const std::string data((std::istreambuf_iterator<char>(in)), {});
  const size_t fixed = sizeof(kMagic) + 4 + 8;
  if (data.size() < fixed || std::memcmp(data.data(), kMagic, sizeof(kMagic)) != 0) {
    throw Error(path + " is not a MoDex model file (bad magic)");
  }
  size_t pos = sizeof(kMagic);
  const auto version = get<std::uint32_t>(data, &pos);
  if (version != kModelFormatVersion) {
    throw Error(path + " has model format version " + std::to_string(version) + "; this build reads version " +
                std::to_string(kModelFormatVersion));
  }
  const auto json_len = get<std::uint64_t>(data, &pos);
  if (json_len > data.size() || pos + json_len + 8 > data.size()) {
    throw Error(path + " is truncated (" + std::to_string(data.size()) + " bytes; the header alone needs more)");
  }
  const std::string json = data.substr(pos, json_len);
  pos += json_len;
  const auto blob_len = get<std::uint64_t>(data, &pos);
  const size_t expected = pos + blob_len + 4;
  if (blob_len > data.size() || expected != data.size()) {
    throw Error(path + " is truncated or padded: " + std::to_string(data.size()) + " bytes, expected " +
                std::to_string(expected));
  }
  *blob = data.substr(pos, blob_len);
  pos += blob_len;
  const auto stored = get<std::uint32_t>(data, &pos);
  if (stored != crc32(data.substr(0, data.size() - 4))) throw Error(path + " is corrupt (CRC mismatch)");
  try {
    *header = nlohmann::json::parse(json);
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": unreadable model header (" + e.what() + ")");
  }
}

namespace {
// CRC32 of the hand's MJCF file, as text ("" when it cannot be read).
std::string handModelDigest(const std::string& mjcf_path) {
  std::ifstream in(mjcf_path, std::ios::binary);
  if (!in) return "";
  std::ostringstream text;
  text << in.rdbuf();
  char hex[9];
  std::snprintf(hex, sizeof hex, "%08x", crc32(text.str()));
  return hex;
}
}  // namespace

void saveModel(const std::string& path, const ModelInfo& info, Mlp& net) {
  torch::serialize::OutputArchive archive;
  net->save(archive);
  std::ostringstream blob;
  archive.save_to(blob);
  nlohmann::json header = info.toJson();
  // which version of the hand's model this one was saved against (checkFor compares)
  if (!header["provenance"].is_object()) header["provenance"] = nlohmann::json::object();
  if (!header["provenance"].contains("hand_model_crc32")) {
    try {
      const std::string digest = handModelDigest(loadHand(info.hand).mjcf_path);
      if (!digest.empty()) header["provenance"]["hand_model_crc32"] = digest;
    } catch (const Error&) {
      // a hand this package does not know: nothing to compare against later
    }
  }
  header["type"] = "model";
  writeContainer(path, header, blob.str());
}

InternalModel loadModel(const std::string& path) {
  nlohmann::json header;
  std::string blob;
  readContainer(path, &header, &blob);
  if (header.value("type", "") != "model") throw Error(path + " is a file of type '" + header.value("type", "?") + "', not a model");
  ModelInfo info = ModelInfo::fromJson(header, path);
  Mlp net(info.inputs(), info.hidden, info.outputs());
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(blob.data(), blob.size());
    net->load(archive);
  } catch (const c10::Error& e) {
    throw Error(path + ": the network weights do not load (" + std::string(e.what_without_backtrace()) + ")");
  }
  return InternalModel(std::move(info), net);
}

}  // namespace modex::learn
