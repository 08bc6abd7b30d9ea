#include "consensus/dds/listener.hpp"

#include <cstdio>
#include <exception>

#include "check.hpp"

namespace consensus::dds {

namespace {

extern "C" void on_data_available(dds_entity_t, void* context) {
  try {
    (*static_cast<std::function<void()>*>(context))();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consensus::dds: exception escaped a data-available listener: %s\n",
                 e.what());
    std::terminate();
  } catch (...) {
    std::fprintf(stderr, "consensus::dds: exception escaped a data-available listener\n");
    std::terminate();
  }
}

}  // namespace

DataAvailableListener::DataAvailableListener(const detail::ReaderBase& reader,
                                             std::function<void()> on_data)
    : reader_(reader.handle()), on_data_(std::move(on_data)) {
  dds_listener_t* listener = dds_create_listener(&on_data_);
  if (listener == nullptr) throw Error(DDS_RETCODE_OUT_OF_RESOURCES, "dds_create_listener");
  dds_lset_data_available(listener, on_data_available);
  const dds_return_t rc = dds_set_listener(reader_, listener);
  dds_delete_listener(listener);  // the reader keeps its own copy
  detail::check(rc, "dds_set_listener");
}

DataAvailableListener::~DataAvailableListener() {
  // Waits for a callback in progress; fails harmlessly if the reader is already deleted.
  dds_set_listener(reader_, nullptr);
}

}  // namespace consensus::dds
