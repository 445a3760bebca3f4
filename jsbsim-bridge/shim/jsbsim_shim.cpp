// A thin extern "C" layer over JSBSim's FGFDMExec for the Rust bridge.
//
// Every entry point catches every C++ exception and turns it into a non-zero
// return code; the message is kept per thread for jsb_last_error(). JSBSim's log
// records go to a callback (the Rust side forwards them to `tracing`).

#include <cstring>
#include <exception>
#include <memory>
#include <sstream>
#include <string>

#include "FGFDMExec.h"
#include "initialization/FGInitialCondition.h"
#include "input_output/FGLog.h"
#include "models/FGOutput.h"
#include "simgear/misc/sg_path.hxx"
#include "simgear/props/props.hxx"

extern "C" {
typedef void (*jsb_log_callback)(int level, const char* message, size_t length);
}

namespace {

thread_local std::string last_error;
thread_local std::string last_logged_error;
jsb_log_callback log_callback = nullptr;

int level_code(JSBSim::LogLevel level) {
  switch (level) {
    case JSBSim::LogLevel::BULK: return 0;
    case JSBSim::LogLevel::DEBUG: return 1;
    case JSBSim::LogLevel::INFO: return 2;
    case JSBSim::LogLevel::WARN: return 3;
    case JSBSim::LogLevel::ERROR: return 4;
    case JSBSim::LogLevel::FATAL: return 5;
    case JSBSim::LogLevel::STDOUT: return 2;
  }
  return 2;
}

// Collects one log record and hands it to the callback when flushed.
class CallbackLogger : public JSBSim::FGLogger {
 public:
  void SetLevel(JSBSim::LogLevel level) override {
    log_level = level;
    buffer.clear();
    location.clear();
  }
  void FileLocation(const std::string& filename, int line) override {
    location = filename + ":" + std::to_string(line) + ": ";
  }
  void Message(const std::string& message) override { buffer += message; }
  void Flush(void) override {
    if (buffer.empty()) return;
    std::string record = location + buffer;
    while (!record.empty() && (record.back() == '\n' || record.back() == '\r')) record.pop_back();
    int code = level_code(log_level);
    if (code >= 4) last_logged_error = record;
    if (log_callback != nullptr && !record.empty()) log_callback(code, record.c_str(), record.size());
    buffer.clear();
    location.clear();
  }

 private:
  std::string buffer;
  std::string location;
};

void install_logger() {
  static thread_local bool installed = false;
  if (!installed) {
    JSBSim::SetLogger(std::make_shared<CallbackLogger>());
    installed = true;
  }
}

// Runs `body`, converting any exception into an error code and message.
template <typename Body>
int guarded(Body body) {
  try {
    last_logged_error.clear();
    return body();
  } catch (const JSBSim::BaseException& error) {
    last_error = error.what();
  } catch (const std::exception& error) {
    last_error = error.what();
  } catch (const std::string& error) {
    last_error = error;
  } catch (const char* error) {
    last_error = error;
  } catch (...) {
    last_error = "unknown C++ exception";
  }
  return 1;
}

// A failed call without an exception: report JSBSim's own last error if it logged one.
int failed(const std::string& what) {
  last_error = last_logged_error.empty() ? what : what + ": " + last_logged_error;
  return 1;
}

JSBSim::FGFDMExec* exec(void* fdm) { return static_cast<JSBSim::FGFDMExec*>(fdm); }

}  // namespace

extern "C" {

void jsb_set_log_callback(jsb_log_callback callback) { log_callback = callback; }

const char* jsb_last_error(void) { return last_error.c_str(); }

int jsb_create(const char* root_dir, int debug_level, void** out) {
  return guarded([&] {
    install_logger();
    JSBSim::FGJSBBase::debug_lvl = static_cast<short>(debug_level);
    auto* fdm = new JSBSim::FGFDMExec();
    fdm->SetDebugLevel(debug_level);
    fdm->SetRootDir(SGPath::fromUtf8(root_dir));
    fdm->SetAircraftPath(SGPath("aircraft"));
    fdm->SetEnginePath(SGPath("engine"));
    fdm->SetSystemsPath(SGPath("systems"));
    *out = fdm;
    return 0;
  });
}

void jsb_destroy(void* fdm) {
  try {
    delete exec(fdm);
  } catch (...) {
  }
}

int jsb_load_model(void* fdm, const char* name) {
  return guarded([&] {
    if (!exec(fdm)->LoadModel(name)) return failed(std::string("cannot load aircraft `") + name + "`");
    return 0;
  });
}

int jsb_load_script(void* fdm, const char* path, double dt) {
  return guarded([&] {
    if (!exec(fdm)->LoadScript(SGPath::fromUtf8(path), dt))
      return failed(std::string("cannot load script `") + path + "`");
    return 0;
  });
}

int jsb_load_ic(void* fdm, const char* path) {
  return guarded([&] {
    if (!exec(fdm)->GetIC()->Load(SGPath::fromUtf8(path), false))
      return failed(std::string("cannot load initial conditions `") + path + "`");
    return 0;
  });
}

int jsb_set_output_path(void* fdm, const char* path) {
  return guarded([&] {
    exec(fdm)->SetOutputPath(SGPath::fromUtf8(path));
    return 0;
  });
}

int jsb_disable_output(void* fdm) {
  return guarded([&] {
    exec(fdm)->GetOutput()->Disable();
    return 0;
  });
}

int jsb_set_dt(void* fdm, double dt) {
  return guarded([&] {
    exec(fdm)->Setdt(dt);
    return 0;
  });
}

double jsb_get_dt(void* fdm) { return exec(fdm)->GetDeltaT(); }

double jsb_sim_time(void* fdm) { return exec(fdm)->GetSimTime(); }

int jsb_run_ic(void* fdm) {
  return guarded([&] {
    if (!exec(fdm)->RunIC()) return failed("RunIC failed");
    return 0;
  });
}

int jsb_run(void* fdm, int* running) {
  return guarded([&] {
    *running = exec(fdm)->Run() ? 1 : 0;
    return 0;
  });
}

int jsb_trim(void* fdm, int mode) {
  return guarded([&] {
    exec(fdm)->DoTrim(mode);
    return 0;
  });
}

int jsb_property(void* fdm, const char* name, void** node) {
  return guarded([&] {
    SGPropertyNode* found = exec(fdm)->GetPropertyManager()->GetNode(name);
    if (found == nullptr) return failed(std::string("no property `") + name + "`");
    *node = found;
    return 0;
  });
}

double jsb_property_get(void* node) {
  try {
    return static_cast<SGPropertyNode*>(node)->getDoubleValue();
  } catch (...) {
    return 0.0 / 0.0;
  }
}

int jsb_property_set(void* node, double value) {
  return guarded([&] {
    if (!static_cast<SGPropertyNode*>(node)->setDoubleValue(value)) return failed("property is read-only");
    return 0;
  });
}

}  // extern "C"
